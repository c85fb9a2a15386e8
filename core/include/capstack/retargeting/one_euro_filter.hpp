#pragma once
// The One Euro filter (Casiez, Roussel, Vogel, CHI 2012) on 3-D points: a low-pass filter whose
// cutoff rises with speed, so slow motion is smoothed and fast motion lags little.
//   cutoff = min_cutoff + beta · |filtered derivative|,  alpha(c) = 1 / (1 + 1/(2π c Δt))

#include <Eigen/Core>

namespace capstack::retargeting {

struct OneEuroParams {
  double min_cutoff = 1.0;        // [Hz]
  double beta = 0.5;              // [s/m]: how fast the cutoff rises with speed
  double derivative_cutoff = 1.0; // [Hz]
};

class OneEuroFilter {
 public:
  explicit OneEuroFilter(OneEuroParams params = {}) : params_(params) {}
  // Filter a sample taken at time t [s]. The first sample passes through; a sample not later than
  // the previous one returns the previous output.
  Eigen::Vector3d filter(const Eigen::Vector3d& x, double t);
  void reset() { initialised_ = false; }
  const OneEuroParams& params() const { return params_; }
  void setParams(const OneEuroParams& p) { params_ = p; }
  bool initialised() const { return initialised_; }
  const Eigen::Vector3d& value() const { return x_prev_; }       // the last output
  const Eigen::Vector3d& derivative() const { return dx_prev_; } // its filtered rate [unit/s]

 private:
  OneEuroParams params_;
  bool initialised_ = false;
  double t_prev_ = 0.0;
  Eigen::Vector3d x_prev_ = Eigen::Vector3d::Zero(), dx_prev_ = Eigen::Vector3d::Zero();
};

}  // namespace capstack::retargeting
