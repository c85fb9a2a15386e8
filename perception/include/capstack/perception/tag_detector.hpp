#pragma once
// AprilTag detection on 8-bit grey images (libapriltag 3). Corners are returned in AprilTag's
// pixel convention ((0,0) is the top-left corner of the first pixel) and in AprilTag's order:
// the tag's bottom-left, bottom-right, top-right, top-left corner as the tag pattern is printed.

#include <nlohmann/json.hpp>
#include <opencv2/core/mat.hpp>

#include <array>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace capstack::perception {

struct DetectorConfig {
  std::string family = "tag36h11";  // tag36h11, tag25h9, tag16h5, tagStandard41h12, tagStandard52h13, tagCircle21h7, tagCircle49h12, tagCustom48h12
  // quad_decimate: quads are found on an image this much smaller (1, 1.5 or an integer 2..8).
  // Unset: the largest of 1, 1.5, 2, 3, 4 that leaves the smallest tag kMinDecimatedTagPixels.
  std::optional<double> decimate;
  // The shortest edge of the smallest tag's black square in the image [px], foreshortening
  // included. Unset: the shorter image side / kDefaultTagFraction.
  std::optional<double> min_tag_pixels;
  int threads = 1;
  double sharpening = 0.25;         // decode_sharpening
  double blur = 0.0;                // quad_sigma (Gaussian blur before quad detection) [px]
  // Fit each quad edge to the full-resolution gradient. Unset: on when decimating (it recovers
  // what decimation loses), off at 1 (the quads already are full resolution).
  std::optional<bool> refine_edges;
  int max_hamming = 1;              // bits corrected; detections with more errors are dropped
  double min_margin = 20.0;         // minimum decision margin (weak decodes are false positives)
};

inline constexpr double kMinDecimatedTagPixels = 24.0;
inline constexpr double kDefaultTagFraction = 20.0;

// `c` with decimate, min_tag_pixels and refine_edges filled in for images of width × height
// (fields already set are kept).
DetectorConfig resolveDetectorConfig(const DetectorConfig& c, int width, int height);

DetectorConfig parseDetectorConfig(const nlohmann::json& j, const std::string& where);

struct TagDetection {
  int id = -1;
  int hamming = 0;
  double margin = 0.0;                          // decision margin
  std::array<std::array<double, 2>, 4> corners;  // AprilTag convention, see above
  std::array<double, 2> centre{};
};

class TagDetector {
 public:
  // Throws std::invalid_argument for an unknown family.
  explicit TagDetector(const DetectorConfig& config);
  ~TagDetector();
  TagDetector(const TagDetector&) = delete;
  TagDetector& operator=(const TagDetector&) = delete;

  const DetectorConfig& config() const { return config_; }
  // `grey` is CV_8UC1 (continuous or not). Replaces the contents of `out`. Unset fields of the
  // config are resolved for the image's size (resolveDetectorConfig).
  void detect(const cv::Mat& grey, std::vector<TagDetection>& out);

  // The family's raw handles, for rendering synthetic tags and for the benchmark's bare call.
  struct Handles;
  Handles& handles() { return *h_; }

 private:
  DetectorConfig config_;
  std::unique_ptr<Handles> h_;
  int width_ = 0, height_ = 0;  // the size the detector's settings were resolved for
};

// The family's pattern geometry: the tag image is total_width² pixels, the black border's outer
// edge (the "tag size") spans width_at_border of them.
struct FamilyGeometry {
  int total_width = 10, width_at_border = 8;
};

// Render tag `id` of `family` as an 8-bit image (total_width² pixels, row 0 at the top of the
// printed tag). Throws std::invalid_argument for an unknown family or id.
cv::Mat renderTagPattern(const std::string& family, int id, FamilyGeometry* geometry = nullptr);

}  // namespace capstack::perception
