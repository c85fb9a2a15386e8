#include "capstack/perception/tag_detector.hpp"

#include "capstack/scenario/json_values.hpp"

#include <apriltag/apriltag.h>
#include <apriltag/tag16h5.h>
#include <apriltag/tag25h9.h>
#include <apriltag/tag36h11.h>
#include <apriltag/tagCircle21h7.h>
#include <apriltag/tagCircle49h12.h>
#include <apriltag/tagCustom48h12.h>
#include <apriltag/tagStandard41h12.h>
#include <apriltag/tagStandard52h13.h>

#include <opencv2/core.hpp>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <stdexcept>

namespace capstack::perception {

namespace {

struct FamilyEntry {
  const char* name;
  apriltag_family_t* (*create)();
  void (*destroy)(apriltag_family_t*);
};

constexpr FamilyEntry kFamilies[] = {
    {"tag36h11", tag36h11_create, tag36h11_destroy},
    {"tag25h9", tag25h9_create, tag25h9_destroy},
    {"tag16h5", tag16h5_create, tag16h5_destroy},
    {"tagStandard41h12", tagStandard41h12_create, tagStandard41h12_destroy},
    {"tagStandard52h13", tagStandard52h13_create, tagStandard52h13_destroy},
    {"tagCircle21h7", tagCircle21h7_create, tagCircle21h7_destroy},
    {"tagCircle49h12", tagCircle49h12_create, tagCircle49h12_destroy},
    {"tagCustom48h12", tagCustom48h12_create, tagCustom48h12_destroy},
};

const FamilyEntry& familyEntry(const std::string& name) {
  for (const auto& f : kFamilies)
    if (name == f.name) return f;
  std::string known;
  for (const auto& f : kFamilies) known += std::string(known.empty() ? "" : ", ") + f.name;
  throw std::invalid_argument("unknown tag family '" + name + "' (" + known + ")");
}

// A family handle that is destroyed with the function that made it.
struct Family {
  explicit Family(const std::string& name) : entry(&familyEntry(name)), fam(entry->create()) {}
  ~Family() { entry->destroy(fam); }
  Family(const Family&) = delete;
  Family& operator=(const Family&) = delete;
  const FamilyEntry* entry;
  apriltag_family_t* fam;
};

}  // namespace

struct TagDetector::Handles {
  explicit Handles(const std::string& family) : fam(family) {}
  Family fam;
  apriltag_detector_t* td = nullptr;
};

DetectorConfig parseDetectorConfig(const nlohmann::json& j, const std::string& where) {
  DetectorConfig c;
  if (j.is_null()) return c;
  if (!j.is_object()) throw std::invalid_argument(where + ": expected an object");
  if (j.contains("family")) c.family = scenario::string(j, "family", where);
  familyEntry(c.family);  // throws for an unknown one
  if (j.contains("decimate")) c.decimate = scenario::number(j["decimate"], where + ".decimate");
  if (j.contains("min_tag_pixels")) c.min_tag_pixels = scenario::number(j["min_tag_pixels"], where + ".min_tag_pixels");
  c.threads = static_cast<int>(scenario::numberOr(j, "threads", c.threads, where));
  c.sharpening = scenario::numberOr(j, "sharpening", c.sharpening, where);
  c.blur = scenario::numberOr(j, "blur", c.blur, where);
  if (j.contains("refine_edges")) c.refine_edges = scenario::boolOr(j, "refine_edges", true, where);
  c.max_hamming = static_cast<int>(scenario::numberOr(j, "max_hamming", c.max_hamming, where));
  c.min_margin = scenario::numberOr(j, "min_margin", c.min_margin, where);
  // libapriltag decimates by 1.5 or by the integer part of the factor, but scales the corners
  // back by the factor itself: other values would misplace every detection.
  if (c.decimate && !(*c.decimate == 1.5 || (*c.decimate >= 1.0 && *c.decimate <= 8.0 && *c.decimate == std::floor(*c.decimate))))
    throw std::invalid_argument(where + ".decimate: must be 1, 1.5 or an integer 2..8");
  if (c.min_tag_pixels && !(*c.min_tag_pixels >= 4.0 && *c.min_tag_pixels <= 16384.0))
    throw std::invalid_argument(where + ".min_tag_pixels: must be 4..16384");
  if (c.threads < 1 || c.threads > 64) throw std::invalid_argument(where + ".threads: must be 1..64");
  if (c.sharpening < 0.0 || c.sharpening > 10.0) throw std::invalid_argument(where + ".sharpening: must be 0..10");
  if (c.blur < 0.0 || c.blur > 10.0) throw std::invalid_argument(where + ".blur: must be 0..10");
  // 3 would build a 1.2 GB lookup table in ~12 s per camera (docs/markers.md).
  if (c.max_hamming < 0 || c.max_hamming > 2) throw std::invalid_argument(where + ".max_hamming: must be 0..2");
  if (c.min_margin < 0.0) throw std::invalid_argument(where + ".min_margin: must be >= 0");
  return c;
}

DetectorConfig resolveDetectorConfig(const DetectorConfig& in, int width, int height) {
  DetectorConfig c = in;
  if (!c.min_tag_pixels) c.min_tag_pixels = std::max(4.0, std::min(width, height) / kDefaultTagFraction);
  if (!c.decimate) {
    c.decimate = 1.0;
    for (const double d : {1.5, 2.0, 3.0, 4.0})
      if (*c.min_tag_pixels / d >= kMinDecimatedTagPixels) c.decimate = d;
  }
  if (!c.refine_edges) c.refine_edges = *c.decimate > 1.0;
  return c;
}

TagDetector::TagDetector(const DetectorConfig& config) : config_(config), h_(std::make_unique<Handles>(config.family)) {
  h_->td = apriltag_detector_create();
  if (!h_->td) throw std::runtime_error("apriltag_detector_create failed");
  apriltag_detector_add_family_bits(h_->td, h_->fam.fam, config.max_hamming);
  h_->td->quad_sigma = static_cast<float>(config.blur);
  h_->td->nthreads = config.threads;
  h_->td->decode_sharpening = config.sharpening;
}

TagDetector::~TagDetector() {
  if (h_ && h_->td) apriltag_detector_destroy(h_->td);
}

void TagDetector::detect(const cv::Mat& grey, std::vector<TagDetection>& out) {
  out.clear();
  if (grey.type() != CV_8UC1) throw std::invalid_argument("TagDetector: expected an 8-bit single-channel image");
  if (grey.cols != width_ || grey.rows != height_) {
    const DetectorConfig r = resolveDetectorConfig(config_, grey.cols, grey.rows);
    h_->td->quad_decimate = static_cast<float>(*r.decimate);
    h_->td->refine_edges = *r.refine_edges;
    width_ = grey.cols;
    height_ = grey.rows;
  }
  image_u8_t im{grey.cols, grey.rows, static_cast<int32_t>(grey.step[0]), grey.data};
  zarray_t* dets = apriltag_detector_detect(h_->td, &im);
  for (int i = 0; i < zarray_size(dets); ++i) {
    apriltag_detection_t* d = nullptr;
    zarray_get(dets, i, &d);
    if (static_cast<double>(d->decision_margin) < config_.min_margin) continue;
    TagDetection t;
    t.id = d->id;
    t.hamming = d->hamming;
    t.margin = static_cast<double>(d->decision_margin);
    for (int k = 0; k < 4; ++k) t.corners[static_cast<std::size_t>(k)] = {d->p[k][0], d->p[k][1]};
    t.centre = {d->c[0], d->c[1]};
    out.push_back(t);
  }
  apriltag_detections_destroy(dets);
}

cv::Mat renderTagPattern(const std::string& family, int id, FamilyGeometry* geometry) {
  Family fam(family);
  if (id < 0 || static_cast<std::uint32_t>(id) >= fam.fam->ncodes)
    throw std::invalid_argument("tag id " + std::to_string(id) + " is not in " + family + " (0.." +
                                std::to_string(fam.fam->ncodes - 1) + ")");
  image_u8_t* im = apriltag_to_image(fam.fam, id);
  cv::Mat view(im->height, im->width, CV_8UC1, im->buf, static_cast<std::size_t>(im->stride));
  cv::Mat copy = view.clone();
  // Debian's libapriltag does not export image_u8_destroy; it is these two frees (both calloc'd).
  std::free(im->buf);
  std::free(im);
  if (geometry) *geometry = {fam.fam->total_width, fam.fam->width_at_border};
  return copy;
}

}  // namespace capstack::perception
