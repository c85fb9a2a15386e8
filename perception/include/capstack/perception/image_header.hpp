#pragma once
// What an encoded camera image declares before anything is decoded: PNG's IHDR (after checking
// every chunk's length and CRC) or a JPEG's frame header (SOFn). The server refuses an image by
// its header — a decompression bomb declares its size in a few bytes — so nothing is decoded
// that does not fit the camera.

#include <cstdint>
#include <stdexcept>
#include <string>
#include <string_view>

namespace capstack::perception {

enum class ImageFormat { Png, Jpeg };

struct ImageHeader {
  ImageFormat format = ImageFormat::Png;
  int width = 0, height = 0;
  int components = 0;        // colour channels: PNG 1..4 (palette: 1), JPEG Nf
  bool progressive = false;  // JPEG SOF2 / PNG Adam7 interlacing
};

// A refused image: `code` is the protocol's error code (invalid_image, image_too_large,
// image_size_mismatch), what() the message for the client.
class ImageError : public std::runtime_error {
 public:
  ImageError(std::string code, const std::string& message) : std::runtime_error(message), code_(std::move(code)) {}
  const std::string& code() const { return code_; }

 private:
  std::string code_;
};

// "image/png", "image/jpeg" by the signature, or nullptr.
const char* imageContentType(std::string_view bytes);

// The header of a PNG or JPEG. PNG: the signature, IHDR first with valid fields, every chunk
// within the bytes and with a matching CRC, IEND at the end (a truncated or corrupted PNG is
// refused here). JPEG: SOI, the marker segments up to the first frame header, a baseline,
// extended or progressive 8-bit Huffman or arithmetic frame with a height (no DNL). Throws
// ImageError("invalid_image") naming what is wrong. Reads nothing beyond `bytes`.
ImageHeader parseImageHeader(std::string_view bytes);

struct ImageLimits {
  int width = 0, height = 0;         // the camera's size; 0: any
  std::int64_t max_pixels = 1 << 24; // the pixel budget
};

// Throws ImageError("image_too_large") over the budget, ImageError("image_size_mismatch") when the
// size is not the camera's.
void checkImageSize(const ImageHeader& header, const ImageLimits& limits);

}  // namespace capstack::perception
