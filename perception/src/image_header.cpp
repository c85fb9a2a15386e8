#include "capstack/perception/image_header.hpp"

#include <zlib.h>

#include <cstddef>
#include <cstdio>

namespace capstack::perception {

namespace {

constexpr std::string_view kPngSignature("\x89PNG\r\n\x1a\n", 8);

[[noreturn]] void invalid(const std::string& message) { throw ImageError("invalid_image", message); }

std::uint32_t be32(const unsigned char* p) {
  return (std::uint32_t{p[0]} << 24) | (std::uint32_t{p[1]} << 16) | (std::uint32_t{p[2]} << 8) | std::uint32_t{p[3]};
}
unsigned be16(const unsigned char* p) { return (unsigned{p[0]} << 8) | unsigned{p[1]}; }

bool chunkTypeValid(const unsigned char* t) {
  for (int k = 0; k < 4; ++k)
    if (!((t[k] >= 'A' && t[k] <= 'Z') || (t[k] >= 'a' && t[k] <= 'z'))) return false;
  return true;
}

ImageHeader parsePng(const unsigned char* b, std::size_t n) {
  ImageHeader h;
  h.format = ImageFormat::Png;
  std::size_t at = kPngSignature.size();
  bool ihdr = false, idat = false;
  for (int index = 0;; ++index) {
    if (n - at < 12)
      invalid("truncated PNG: " + std::to_string(n - at) + " bytes at byte " + std::to_string(at) +
              " where a chunk or IEND should be");
    const std::uint32_t length = be32(b + at);
    const unsigned char* type = b + at + 4;
    if (!chunkTypeValid(type))
      invalid("corrupt PNG: chunk " + std::to_string(index) + " at byte " + std::to_string(at) + " has no valid type");
    const std::string name(reinterpret_cast<const char*>(type), 4);
    if (length > 0x7FFFFFFFu || length > n - at - 12)
      invalid("truncated PNG: chunk " + name + " at byte " + std::to_string(at) + " declares " + std::to_string(length) +
              " bytes, " + std::to_string(n - at - 12) + " follow");
    const unsigned char* data = type + 4;
    const std::uint32_t stored = be32(data + length);
    uLong crc = crc32(0L, Z_NULL, 0);
    crc = crc32(crc, type, 4u + static_cast<uInt>(length));
    if (static_cast<std::uint32_t>(crc) != stored)
      invalid("corrupt PNG: CRC error in chunk " + name + " at byte " + std::to_string(at));
    if (index == 0) {
      if (name != "IHDR" || length != 13) invalid("invalid PNG: the first chunk is not a 13-byte IHDR");
      const std::uint32_t w = be32(data), ht = be32(data + 4);
      const int depth = data[8], colour = data[9];
      if (w == 0 || ht == 0 || w > 0x7FFFFFFFu || ht > 0x7FFFFFFFu) invalid("invalid PNG: IHDR declares a size of 0 or over 2^31");
      bool ok = false;
      switch (colour) {
        case 0: ok = depth == 1 || depth == 2 || depth == 4 || depth == 8 || depth == 16; h.components = 1; break;
        case 3: ok = depth == 1 || depth == 2 || depth == 4 || depth == 8; h.components = 1; break;
        case 2: ok = depth == 8 || depth == 16; h.components = 3; break;
        case 4: ok = depth == 8 || depth == 16; h.components = 2; break;
        case 6: ok = depth == 8 || depth == 16; h.components = 4; break;
        default: break;
      }
      if (!ok) invalid("invalid PNG: IHDR colour type " + std::to_string(colour) + " with bit depth " + std::to_string(depth));
      if (data[10] != 0 || data[11] != 0 || data[12] > 1) invalid("invalid PNG: unknown compression, filter or interlace method");
      // Sizes over 2^31 pixels per side were refused above; the product is checked by checkImageSize.
      h.width = static_cast<int>(w);
      h.height = static_cast<int>(ht);
      h.progressive = data[12] == 1;
      ihdr = true;
    } else if (name == "IHDR") {
      invalid("invalid PNG: a second IHDR at byte " + std::to_string(at));
    }
    if (name == "IDAT") idat = true;
    at += 12 + static_cast<std::size_t>(length);
    if (name == "IEND") break;  // what follows IEND is not part of the image (libpng ignores it too)
  }
  if (!ihdr || !idat) invalid("invalid PNG: no image data (IDAT)");
  return h;
}

ImageHeader parseJpeg(const unsigned char* b, std::size_t n) {
  std::size_t at = 2;  // after SOI
  for (;;) {
    if (at >= n) invalid("truncated JPEG: it ends before the frame header (SOF)");
    if (b[at] != 0xFF) invalid("corrupt JPEG: no marker at byte " + std::to_string(at) + " before the frame header");
    while (at < n && b[at] == 0xFF) ++at;  // fill bytes
    if (at >= n) invalid("truncated JPEG: it ends before the frame header (SOF)");
    const unsigned m = b[at++];
    if (m == 0x01 || (m >= 0xD0 && m <= 0xD7)) continue;  // TEM, RSTn: no length
    if (m == 0x00 || m == 0xD8 || m == 0xD9 || m == 0xDA) {
      char code[8];
      std::snprintf(code, sizeof code, "0x%02X", m);
      invalid(std::string("corrupt JPEG: marker ") + code + " at byte " + std::to_string(at - 1) + " before the frame header (SOF)");
    }
    if (n - at < 2) invalid("truncated JPEG: a marker segment at byte " + std::to_string(at - 2) + " has no length");
    const unsigned length = be16(b + at);
    if (length < 2) invalid("corrupt JPEG: a marker segment at byte " + std::to_string(at - 2) + " has length " + std::to_string(length));
    if (length > n - at)
      invalid("truncated JPEG: a marker segment at byte " + std::to_string(at - 2) + " declares " + std::to_string(length) +
              " bytes, " + std::to_string(n - at) + " follow");
    const bool sof = m >= 0xC0 && m <= 0xCF && m != 0xC4 && m != 0xC8 && m != 0xCC;
    if (!sof) {
      at += length;
      continue;
    }
    if (m == 0xC3 || m == 0xCB) invalid("lossless JPEG is not supported");
    if ((m >= 0xC5 && m <= 0xC7) || m >= 0xCD) invalid("hierarchical JPEG is not supported");
    const unsigned char* s = b + at;
    if (length < 8) invalid("corrupt JPEG: a frame header of " + std::to_string(length) + " bytes");
    const int precision = s[2];
    const unsigned height = be16(s + 3), width = be16(s + 5);
    const int nf = s[7];
    if (precision != 8) invalid("JPEG with " + std::to_string(precision) + "-bit samples is not supported (8-bit only)");
    if (nf < 1 || nf > 4 || length != 8u + 3u * static_cast<unsigned>(nf))
      invalid("corrupt JPEG: a frame header with " + std::to_string(nf) + " components in " + std::to_string(length) + " bytes");
    if (width == 0) invalid("corrupt JPEG: the frame header declares a width of 0");
    if (height == 0) invalid("JPEG whose height is given later (DNL marker) is not supported");
    ImageHeader h;
    h.format = ImageFormat::Jpeg;
    h.width = static_cast<int>(width);
    h.height = static_cast<int>(height);
    h.components = nf;
    h.progressive = m == 0xC2 || m == 0xCA;
    return h;
  }
}

}  // namespace

const char* imageContentType(std::string_view b) {
  if (b.size() >= kPngSignature.size() && b.substr(0, kPngSignature.size()) == kPngSignature) return "image/png";
  if (b.size() >= 3 && static_cast<unsigned char>(b[0]) == 0xFF && static_cast<unsigned char>(b[1]) == 0xD8 &&
      static_cast<unsigned char>(b[2]) == 0xFF)
    return "image/jpeg";
  return nullptr;
}

ImageHeader parseImageHeader(std::string_view bytes) {
  const char* type = imageContentType(bytes);
  if (!type) invalid("the image is neither PNG nor JPEG");
  const auto* b = reinterpret_cast<const unsigned char*>(bytes.data());
  return type[6] == 'p' ? parsePng(b, bytes.size()) : parseJpeg(b, bytes.size());
}

void checkImageSize(const ImageHeader& h, const ImageLimits& limits) {
  const std::string size = std::to_string(h.width) + "x" + std::to_string(h.height);
  const std::int64_t pixels = std::int64_t{h.width} * std::int64_t{h.height};
  if (pixels > limits.max_pixels)
    throw ImageError("image_too_large", "the image declares " + size + " pixels (" + std::to_string(pixels) +
                                            "), over the limit of " + std::to_string(limits.max_pixels) +
                                            " (perception.max_image_pixels); not decoded");
  if ((limits.width > 0 && h.width != limits.width) || (limits.height > 0 && h.height != limits.height))
    throw ImageError("image_size_mismatch", "the image is " + size + ", the camera is configured for " +
                                                std::to_string(limits.width) + "x" + std::to_string(limits.height) +
                                                "; not decoded");
}

}  // namespace capstack::perception
