#include "capstack/perception/tag_render.hpp"

#include "capstack/perception/tag_detector.hpp"

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace capstack::perception {

cv::Mat renderTags(const CameraConfig& camera, const std::vector<RenderedTag>& tags, const RenderOptions& o,
                   const std::string& family) {
  const int S = std::max(1, o.supersample);
  const int k = std::max(1, o.pattern_scale);
  cv::Mat canvas(camera.height * S, camera.width * S, CV_8UC1, cv::Scalar(o.background));
  for (const RenderedTag& t : tags) {
    FamilyGeometry g;
    const cv::Mat pattern = renderTagPattern(family, t.id, &g);
    // Pattern pixels: 0 black, 255 white (the family's white border included); map to our levels.
    cv::Mat levels;
    pattern.convertTo(levels, CV_8U, (o.white - o.black) / 255.0, o.black);
    cv::Mat source;
    cv::resize(levels, source, cv::Size(), k, k, cv::INTER_NEAREST);
    // Source pixel (j, i) (index coordinates, centres at integers) → tag plane (x right, y up) [m].
    const double unit = t.size / g.width_at_border;  // metres per pattern pixel
    const double half = g.total_width / 2.0;
    Eigen::Matrix3d B;
    B << unit / k, 0.0, (0.5 / k - half) * unit,  //
        0.0, -unit / k, (half - 0.5 / k) * unit,   //
        0.0, 0.0, 1.0;
    // Tag plane → camera pixels (OpenCV convention) through [r1 r2 t].
    const Eigen::Matrix3d R = t.X_CT.linear();
    Eigen::Matrix3d P;
    P.col(0) = R.col(0);
    P.col(1) = R.col(1);
    P.col(2) = t.X_CT.translation();
    Eigen::Matrix3d K;
    K << camera.K.fx, 0.0, camera.K.cx, 0.0, camera.K.fy, camera.K.cy, 0.0, 0.0, 1.0;
    // Camera pixel u → canvas index S (u + ½) − ½.
    Eigen::Matrix3d A;
    A << S, 0.0, 0.5 * S - 0.5, 0.0, S, 0.5 * S - 0.5, 0.0, 0.0, 1.0;
    const Eigen::Matrix3d H = A * K * P * B;
    // Warp only into the bounding box of the projected pattern (plus a margin).
    const double W = static_cast<double>(source.cols);
    double x0 = 1e18, y0 = 1e18, x1 = -1e18, y1 = -1e18;
    for (const Eigen::Vector2d& c : {Eigen::Vector2d(-0.5, -0.5), Eigen::Vector2d(W - 0.5, -0.5), Eigen::Vector2d(W - 0.5, W - 0.5),
                                    Eigen::Vector2d(-0.5, W - 0.5)}) {
      const Eigen::Vector3d h = H * Eigen::Vector3d(c.x(), c.y(), 1.0);
      if (h.z() <= 0.0) throw std::invalid_argument("renderTags: the tag is behind the camera");
      x0 = std::min(x0, h.x() / h.z());
      x1 = std::max(x1, h.x() / h.z());
      y0 = std::min(y0, h.y() / h.z());
      y1 = std::max(y1, h.y() / h.z());
    }
    const cv::Rect box = cv::Rect(cv::Point(static_cast<int>(std::floor(x0)) - 2, static_cast<int>(std::floor(y0)) - 2),
                                  cv::Point(static_cast<int>(std::ceil(x1)) + 3, static_cast<int>(std::ceil(y1)) + 3)) &
                         cv::Rect(0, 0, canvas.cols, canvas.rows);
    if (box.empty()) continue;
    Eigen::Matrix3d shift = Eigen::Matrix3d::Identity();
    shift(0, 2) = -box.x;
    shift(1, 2) = -box.y;
    const Eigen::Matrix3d Hb = shift * H;
    cv::Matx33d Hcv;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) Hcv(r, c) = Hb(r, c);
    cv::Mat mask(source.size(), CV_8UC1, cv::Scalar(255)), warped_mask, warped;
    cv::warpPerspective(source, warped, Hcv, box.size(), cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(o.background));
    cv::warpPerspective(mask, warped_mask, Hcv, box.size(), cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(0));
    // Blend by coverage so that the tag's outline is antialiased against what was drawn before.
    cv::Mat roi = canvas(box);
    cv::Mat cf, wf, mf;
    roi.convertTo(cf, CV_32F);
    warped.convertTo(wf, CV_32F);
    warped_mask.convertTo(mf, CV_32F, 1.0 / 255.0);
    cv::Mat blended = cf.mul(1.0 - mf) + wf.mul(mf);
    blended.convertTo(roi, CV_8U);
  }
  cv::Mat image;
  cv::resize(canvas, image, cv::Size(camera.width, camera.height), 0, 0, cv::INTER_AREA);
  if (o.noise_sigma > 0.0) {
    cv::RNG rng(o.seed);
    cv::Mat noise(image.size(), CV_32F);
    rng.fill(noise, cv::RNG::NORMAL, 0.0, o.noise_sigma);
    cv::Mat f;
    image.convertTo(f, CV_32F);
    f += noise;
    f.convertTo(image, CV_8U);  // saturating
  }
  return image;
}

}  // namespace capstack::perception
