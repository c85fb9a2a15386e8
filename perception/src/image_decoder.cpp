#include "capstack/perception/image_decoder.hpp"

#include <opencv2/imgcodecs.hpp>

#include <csetjmp>
#include <cstdio>
// jpeglib.h needs size_t and FILE declared first.
#include <jpeglib.h>

namespace capstack::perception {

namespace {

struct JpegErrors {
  jpeg_error_mgr mgr;       // first: libjpeg hands back a pointer to it
  jpeg_progress_mgr progress;
  std::jmp_buf jump;
  char message[JMSG_LENGTH_MAX];
};

[[noreturn]] void onError(j_common_ptr cinfo) {
  auto* e = reinterpret_cast<JpegErrors*>(cinfo->err);
  (*cinfo->err->format_message)(cinfo, e->message);
  std::longjmp(e->jump, 1);
}

// Level −1 is a warning: libjpeg's "Premature end of JPEG file", "Corrupt JPEG data: ...". A
// frame with one of them has lost data (libjpeg fills it with grey), so it is an error here.
void onMessage(j_common_ptr cinfo, int level) {
  if (level < 0) onError(cinfo);
}

void onProgress(j_common_ptr cinfo) {
  auto* d = reinterpret_cast<j_decompress_ptr>(cinfo);
  if (d->input_scan_number > kMaxJpegScans) {
    auto* e = reinterpret_cast<JpegErrors*>(cinfo->err);
    std::snprintf(e->message, sizeof e->message, "a progressive JPEG with more than %d scans", kMaxJpegScans);
    std::longjmp(e->jump, 1);
  }
}

// Plain C data only between setjmp and longjmp (no destructors are skipped).
bool decodeJpeg(const unsigned char* data, std::size_t size, cv::Mat& out, JpegErrors& errors) {
  jpeg_decompress_struct cinfo;
  cinfo.err = jpeg_std_error(&errors.mgr);
  errors.mgr.error_exit = onError;
  errors.mgr.emit_message = onMessage;
  errors.message[0] = '\0';
  jpeg_create_decompress(&cinfo);
  if (setjmp(errors.jump)) {
    jpeg_destroy_decompress(&cinfo);
    return false;
  }
  errors.progress.progress_monitor = onProgress;
  cinfo.progress = &errors.progress;
  jpeg_mem_src(&cinfo, data, static_cast<unsigned long>(size));
  jpeg_read_header(&cinfo, TRUE);
  if (static_cast<int>(cinfo.image_width) != out.cols || static_cast<int>(cinfo.image_height) != out.rows) {
    std::snprintf(errors.message, sizeof errors.message, "libjpeg reads a %ux%u frame, the header said %dx%d",
                  cinfo.image_width, cinfo.image_height, out.cols, out.rows);
    jpeg_destroy_decompress(&cinfo);
    return false;
  }
  cinfo.out_color_space = JCS_GRAYSCALE;
  jpeg_start_decompress(&cinfo);
  while (cinfo.output_scanline < cinfo.output_height) {
    JSAMPROW row = out.ptr<unsigned char>(static_cast<int>(cinfo.output_scanline));
    jpeg_read_scanlines(&cinfo, &row, 1);
  }
  jpeg_finish_decompress(&cinfo);  // reads up to EOI: warnings about what follows the scan count too
  jpeg_destroy_decompress(&cinfo);
  return true;
}

}  // namespace

void decodeGrey(std::string_view bytes, const ImageHeader& header, cv::Mat& out) {
  if (header.format == ImageFormat::Jpeg) {
    out.create(header.height, header.width, CV_8UC1);
    JpegErrors errors;
    if (!decodeJpeg(reinterpret_cast<const unsigned char*>(bytes.data()), bytes.size(), out, errors))
      throw ImageError("invalid_image", std::string("corrupt JPEG: ") + errors.message);
    return;
  }
  const cv::Mat raw(1, static_cast<int>(bytes.size()), CV_8UC1, const_cast<char*>(bytes.data()));
  cv::Mat grey;
  try {
    grey = cv::imdecode(raw, cv::IMREAD_GRAYSCALE);
  } catch (const cv::Exception&) {
    grey.release();
  }
  if (grey.empty()) throw ImageError("invalid_image", "corrupt PNG: its image data could not be decoded");
  if (grey.cols != header.width || grey.rows != header.height)
    throw ImageError("invalid_image", "corrupt PNG: decoded to another size than its IHDR");
  out = grey;
}

}  // namespace capstack::perception
