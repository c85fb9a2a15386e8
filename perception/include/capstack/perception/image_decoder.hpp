#pragma once
// Decoding a camera image whose header was checked (image_header.hpp) to 8-bit grey. JPEG through
// libjpeg with an error manager that treats every warning as an error (libjpeg only warns about
// a truncated file or corrupt entropy-coded data and fills the rest with grey), and a limit on
// the number of progressive scans; PNG through OpenCV (libpng), its chunks already verified.

#include "capstack/perception/image_header.hpp"

#include <opencv2/core/mat.hpp>

#include <string_view>

namespace capstack::perception {

inline constexpr int kMaxJpegScans = 100;  // real progressive JPEGs have ~10

// `out` becomes a CV_8UC1 image of header.width × header.height. Throws ImageError
// ("invalid_image") with libjpeg's message for a corrupt or truncated image.
void decodeGrey(std::string_view bytes, const ImageHeader& header, cv::Mat& out);

}  // namespace capstack::perception
