// AprilTag detection on real photos with reference corners (../shared/data/apriltag/, from the
// AprilTag project's own tests): every reference tag is found with its id, corners within 0.2 px
// at the reference's settings and within 0.5 px at capstack's defaults for the image's size
// (decoded the way the server decodes camera images).
#include "capstack/perception/image_decoder.hpp"
#include "capstack/perception/tag_detector.hpp"

#include "test_paths.hpp"

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>

using namespace capstack::perception;

namespace {

struct Reference {
  int id = -1;
  double c[4][2] = {};
};

// "id, (x0 y0), (x1 y1), (x2 y2), (x3 y3)"
std::vector<Reference> readReference(const std::string& path) {
  std::vector<Reference> out;
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    for (char& ch : line)
      if (ch == ',' || ch == '(' || ch == ')') ch = ' ';
    std::istringstream s(line);
    Reference r;
    s >> r.id;
    for (auto& p : r.c) s >> p[0] >> p[1];
    if (s) out.push_back(r);
  }
  return out;
}

double cornerError(const Reference& r, const TagDetection& d) {
  double e = 0.0;
  for (std::size_t k = 0; k < 4; ++k)
    for (std::size_t a = 0; a < 2; ++a) e = std::max(e, std::abs(r.c[k][a] - d.corners[k][a]));
  return e;
}

void checkPhoto(const std::string& stem, const DetectorConfig* given, double tolerance) {
  CAPSTACK_REQUIRE_SHARED(jpg, "data/apriltag/" + stem + ".jpg");
  CAPSTACK_REQUIRE_SHARED(txt, "data/apriltag/" + stem + ".txt");
  const std::vector<Reference> refs = readReference(txt);
  ASSERT_FALSE(refs.empty()) << txt;
  std::ostringstream read;
  read << std::ifstream(jpg, std::ios::binary).rdbuf();
  const std::string bytes = read.str();
  cv::Mat grey;
  decodeGrey(bytes, parseImageHeader(bytes), grey);
  ASSERT_FALSE(grey.empty()) << jpg;
  // The reference's settings: full resolution quads, no edge refinement, every decode kept.
  DetectorConfig cfg;
  cfg.decimate = 1.0;
  cfg.refine_edges = false;
  cfg.min_margin = 0.0;
  cfg.max_hamming = 2;
  if (given) cfg = *given;
  const DetectorConfig resolved = resolveDetectorConfig(cfg, grey.cols, grey.rows);
  TagDetector det(cfg);
  std::vector<TagDetection> found;
  det.detect(grey, found);
  std::map<int, int> ref_count, found_count;
  for (const auto& r : refs) ++ref_count[r.id];
  for (const auto& d : found) ++found_count[d.id];
  EXPECT_EQ(found_count, ref_count) << "ids and counts of " << stem;
  double worst = 0.0;
  std::vector<bool> used(found.size(), false);
  for (const auto& r : refs) {
    double best = 1e9;
    std::size_t bi = 0;
    for (std::size_t i = 0; i < found.size(); ++i)
      if (!used[i] && found[i].id == r.id && cornerError(r, found[i]) < best) {
        best = cornerError(r, found[i]);
        bi = i;
      }
    ASSERT_LT(best, 1e9) << "tag " << r.id << " at (" << r.c[0][0] << ", " << r.c[0][1] << ") not found in " << stem;
    used[bi] = true;
    EXPECT_LT(best, tolerance) << "tag " << r.id << " at (" << r.c[0][0] << ", " << r.c[0][1] << ") in " << stem;
    worst = std::max(worst, best);
  }
  std::printf("[ photo    ] %s (%dx%d, decimate %.1f, refine_edges %d): %zu tags, worst corner difference %.3f px\n",
              stem.c_str(), grey.cols, grey.rows, *resolved.decimate, *resolved.refine_edges ? 1 : 0, refs.size(), worst);
}

}  // namespace

TEST(MarkersPhotos, NasaKennedy33369213973) { checkPhoto("33369213973_9d9bb4cc96_c", nullptr, 0.2); }
TEST(MarkersPhotos, NasaKennedy34139872896) { checkPhoto("34139872896_defdb2f8d9_c", nullptr, 0.2); }

// capstack's defaults (DetectorConfig{}: max_hamming 1, min_margin 20, decimation and edge
// refinement from the image size). Decimation 2 used to be the default and finds 9 of the 12
// and 7 of the 10 tags.
const DetectorConfig kDefaults;
TEST(MarkersPhotos, DefaultsNasaKennedy33369213973) { checkPhoto("33369213973_9d9bb4cc96_c", &kDefaults, 0.5); }
TEST(MarkersPhotos, DefaultsNasaKennedy34139872896) { checkPhoto("34139872896_defdb2f8d9_c", &kDefaults, 0.5); }
