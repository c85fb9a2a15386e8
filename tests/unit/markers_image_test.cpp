// Camera images before and during decoding (perception/image_header.hpp, image_decoder.hpp):
// sizes read from PNG IHDR / JPEG SOF without decoding, decompression bombs, truncated and
// corrupt files, and the detector settings derived from the image size.
#include "capstack/perception/image_decoder.hpp"
#include "capstack/perception/image_header.hpp"
#include "capstack/perception/tag_detector.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <zlib.h>

#include <chrono>
#include <cstdint>
#include <string>
#include <vector>

using namespace capstack::perception;
using ::testing::HasSubstr;

namespace {

// A textured grey test picture (JPEG needs entropy-coded detail to be worth truncating).
cv::Mat picture(int w, int h) {
  cv::Mat m(h, w, CV_8UC1);
  cv::RNG rng(7);
  rng.fill(m, cv::RNG::UNIFORM, 0, 256);
  cv::GaussianBlur(m, m, cv::Size(5, 5), 1.5);
  cv::rectangle(m, cv::Rect(w / 4, h / 4, w / 2, h / 2), cv::Scalar(20), cv::FILLED);
  return m;
}

std::string encode(const cv::Mat& m, const std::string& ext, const std::vector<int>& params = {}) {
  std::vector<unsigned char> buf;
  cv::imencode(ext, m, buf, params);
  return {buf.begin(), buf.end()};
}

std::string be32(std::uint32_t v) {
  return {static_cast<char>(v >> 24), static_cast<char>(v >> 16), static_cast<char>(v >> 8), static_cast<char>(v)};
}

std::string pngChunk(const std::string& type, const std::string& data) {
  const std::string td = type + data;
  const auto crc = static_cast<std::uint32_t>(crc32(0L, reinterpret_cast<const Bytef*>(td.data()), static_cast<uInt>(td.size())));
  return be32(static_cast<std::uint32_t>(data.size())) + td + be32(crc);
}

// A small PNG that declares width × height: a valid chunk structure, a few rows of real data.
std::string pngBomb(std::uint32_t w, std::uint32_t h) {
  const std::string ihdr = be32(w) + be32(h) + std::string("\x08\x00\x00\x00\x00", 5);
  std::string rows(4096, '\0');
  uLongf n = compressBound(static_cast<uLong>(rows.size()));
  std::string z(n, '\0');
  compress(reinterpret_cast<Bytef*>(z.data()), &n, reinterpret_cast<const Bytef*>(rows.data()), static_cast<uLong>(rows.size()));
  z.resize(n);
  return std::string("\x89PNG\r\n\x1a\n", 8) + pngChunk("IHDR", ihdr) + pngChunk("IDAT", z) + pngChunk("IEND", "");
}

// A real JPEG whose frame header is rewritten to declare width × height.
std::string jpegBomb(const std::string& jpeg, unsigned w, unsigned h) {
  std::string b = jpeg;
  for (std::size_t i = 2; i + 9 < b.size();) {
    const auto m = static_cast<unsigned char>(b[i + 1]);
    const std::size_t len = (static_cast<unsigned char>(b[i + 2]) << 8) | static_cast<unsigned char>(b[i + 3]);
    if (m == 0xC0 || m == 0xC2) {
      b[i + 5] = static_cast<char>(h >> 8);
      b[i + 6] = static_cast<char>(h);
      b[i + 7] = static_cast<char>(w >> 8);
      b[i + 8] = static_cast<char>(w);
      return b;
    }
    i += 2 + len;
  }
  ADD_FAILURE() << "no frame header";
  return b;
}

std::string codeOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const ImageError& e) {
    return e.code() + ": " + e.what();
  }
  return "";
}

}  // namespace

TEST(MarkersImage, HeadersOfGoodImages) {
  const cv::Mat m = picture(64, 48);
  const ImageHeader png = parseImageHeader(encode(m, ".png"));
  EXPECT_EQ(png.format, ImageFormat::Png);
  EXPECT_EQ((std::pair{png.width, png.height}), (std::pair{64, 48}));
  EXPECT_EQ(png.components, 1);
  cv::Mat colour;
  cv::cvtColor(m, colour, cv::COLOR_GRAY2BGR);
  const ImageHeader jpg = parseImageHeader(encode(colour, ".jpg"));
  EXPECT_EQ(jpg.format, ImageFormat::Jpeg);
  EXPECT_EQ((std::pair{jpg.width, jpg.height}), (std::pair{64, 48}));
  EXPECT_EQ(jpg.components, 3);
  EXPECT_FALSE(jpg.progressive);
  EXPECT_TRUE(parseImageHeader(encode(m, ".jpg", {cv::IMWRITE_JPEG_PROGRESSIVE, 1})).progressive);
  EXPECT_NO_THROW(checkImageSize(png, {64, 48, 1 << 24}));
  EXPECT_EQ(imageContentType("GIF89a"), nullptr);
  EXPECT_THAT(codeOf([] { parseImageHeader("GIF89a"); }), HasSubstr("invalid_image: the image is neither PNG nor JPEG"));
}

// A 389 KB PNG declaring 20000×20000 used to decode for 10 s and 480 MB: now its header refuses it.
TEST(MarkersImage, BombsAreRefusedByTheirHeader) {
  const std::string png = pngBomb(20000, 20000);
  const std::string jpg = jpegBomb(encode(picture(64, 48), ".jpg"), 20000, 20000);
  for (const std::string* b : {&png, &jpg}) {
    const auto t0 = std::chrono::steady_clock::now();
    const ImageHeader h = parseImageHeader(*b);
    EXPECT_EQ((std::pair{h.width, h.height}), (std::pair{20000, 20000}));
    EXPECT_THAT(codeOf([&] { checkImageSize(h, {640, 480, 1 << 24}); }),
                HasSubstr("image_too_large: the image declares 20000x20000 pixels (400000000), over the limit of 16777216"));
    EXPECT_THAT(codeOf([&] { checkImageSize(h, {0, 0, 1LL << 30}); }), "");
    EXPECT_THAT(codeOf([&] { checkImageSize(h, {640, 480, 1LL << 30}); }),
                HasSubstr("image_size_mismatch: the image is 20000x20000, the camera is configured for 640x480"));
    EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 0.01);
  }
}

TEST(MarkersImage, BrokenPngsAreRefusedByTheirChunks) {
  const std::string png = encode(picture(64, 48), ".png");
  EXPECT_THAT(codeOf([&] { parseImageHeader(png.substr(0, png.size() / 2)); }), HasSubstr("invalid_image: truncated PNG"));
  EXPECT_THAT(codeOf([&] { parseImageHeader(png.substr(0, png.size() - 12)); }), HasSubstr("truncated PNG"));  // no IEND
  std::string flipped = png;
  flipped[png.size() / 2] = static_cast<char>(flipped[png.size() / 2] ^ 0x10);
  EXPECT_THAT(codeOf([&] { parseImageHeader(flipped); }), HasSubstr("invalid_image: corrupt PNG: CRC error in chunk IDAT"));
  std::string length = png;
  length[33] = '\x7f';  // the first chunk after IHDR declares ~2 GB
  EXPECT_THAT(codeOf([&] { parseImageHeader(length); }), HasSubstr("declares"));
  EXPECT_THAT(codeOf([&] { parseImageHeader(std::string("\x89PNG\r\n\x1a\n", 8) + std::string(64, '\0')); }),
              HasSubstr("invalid_image"));
  // Every prefix is refused before decoding.
  for (std::size_t n = 0; n < png.size(); ++n)
    ASSERT_THAT(codeOf([&] { parseImageHeader(png.substr(0, n)); }), HasSubstr("invalid_image")) << n;
}

TEST(MarkersImage, TruncatedAndCorruptJpegsAreInvalid) {
  cv::Mat colour;
  cv::cvtColor(picture(160, 120), colour, cv::COLOR_GRAY2BGR);
  for (const bool progressive : {false, true}) {
    const std::string jpg = encode(colour, ".jpg", {cv::IMWRITE_JPEG_QUALITY, 90, cv::IMWRITE_JPEG_PROGRESSIVE, progressive ? 1 : 0});
    const ImageHeader h = parseImageHeader(jpg);
    cv::Mat grey;
    decodeGrey(jpg, h, grey);
    // The same pixels OpenCV's decoder gives (it uses the same libjpeg).
    const cv::Mat ref = cv::imdecode(std::vector<unsigned char>(jpg.begin(), jpg.end()), cv::IMREAD_GRAYSCALE);
    EXPECT_EQ(cv::norm(grey, ref, cv::NORM_INF), 0.0);
    for (const double f : {0.5, 0.9}) {
      const std::string cut = jpg.substr(0, static_cast<std::size_t>(f * static_cast<double>(jpg.size())));
      EXPECT_THAT(codeOf([&] { decodeGrey(cut, parseImageHeader(cut), grey); }),
                  HasSubstr("invalid_image: corrupt JPEG: Premature end of JPEG file"))
          << f << (progressive ? " progressive" : "");
    }
    // Every prefix is refused, by its header or by the decoder; nothing is read beyond the bytes.
    for (std::size_t n = 0; n < jpg.size(); n += 7)
      ASSERT_THAT(codeOf([&] { decodeGrey(jpg.substr(0, n), parseImageHeader(jpg.substr(0, n)), grey); }),
                  HasSubstr("invalid_image"))
          << n;
  }
  // Corrupt entropy-coded data: a restart marker in the middle of the scan.
  const std::string jpg = encode(colour, ".jpg", {cv::IMWRITE_JPEG_QUALITY, 90});
  std::string corrupt = jpg;
  corrupt[jpg.size() / 2] = '\xFF';
  corrupt[jpg.size() / 2 + 1] = '\xD3';
  cv::Mat grey;
  EXPECT_THAT(codeOf([&] { decodeGrey(corrupt, parseImageHeader(corrupt), grey); }), HasSubstr("invalid_image: corrupt JPEG: Corrupt JPEG data"));
}

TEST(MarkersImage, DetectorDefaultsFollowTheImageSize) {
  const DetectorConfig defaults;
  DetectorConfig r = resolveDetectorConfig(defaults, 640, 480);  // smallest tag 24 px: full resolution
  EXPECT_EQ((std::tuple{*r.min_tag_pixels, *r.decimate, *r.refine_edges}), (std::tuple{24.0, 1.0, false}));
  r = resolveDetectorConfig(defaults, 1280, 720);  // 36 px: 1.5
  EXPECT_EQ((std::tuple{*r.min_tag_pixels, *r.decimate, *r.refine_edges}), (std::tuple{36.0, 1.5, true}));
  r = resolveDetectorConfig(defaults, 1920, 1080);  // 54 px: 2
  EXPECT_EQ((std::tuple{*r.decimate, *r.refine_edges}), (std::tuple{2.0, true}));
  DetectorConfig c;
  c.min_tag_pixels = 100.0;  // large tags only: 4
  EXPECT_EQ(*resolveDetectorConfig(c, 640, 480).decimate, 4.0);
  c.decimate = 2.0;  // given: kept
  c.refine_edges = false;
  r = resolveDetectorConfig(c, 640, 480);
  EXPECT_EQ((std::tuple{*r.decimate, *r.refine_edges}), (std::tuple{2.0, false}));
}
