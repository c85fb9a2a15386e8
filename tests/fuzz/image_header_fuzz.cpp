// libFuzzer target for camera images (perception/image_header.cpp, image_decoder.cpp): any byte
// string must be refused with an ImageError or give a header; a header that fits a small pixel
// budget must decode or be refused, never crash, hang, read out of bounds or leak.
#include "capstack/perception/image_decoder.hpp"
#include "capstack/perception/image_header.hpp"

#include <cstddef>
#include <cstdint>
#include <string_view>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace capstack::perception;
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  try {
    const ImageHeader h = parseImageHeader(bytes);
    if (h.width <= 0 || h.height <= 0) __builtin_trap();
    checkImageSize(h, {0, 0, 1 << 16});  // small: the fuzzer explores the decoder, not large allocations
    cv::Mat grey;
    decodeGrey(bytes, h, grey);
    if (grey.cols != h.width || grey.rows != h.height || grey.type() != CV_8UC1) __builtin_trap();
  } catch (const ImageError& e) {
    if (e.code().empty() || std::string_view(e.what()).empty()) __builtin_trap();
  }
  return 0;
}
