#include "capstack/perception/object_tracker.hpp"

#include "capstack/scenario/json_values.hpp"

#include <algorithm>
#include <stdexcept>

namespace capstack::perception {

TrackerConfig parseTrackerConfig(const nlohmann::json& j, const std::string& where) {
  TrackerConfig c;
  if (j.is_null()) return c;
  if (!j.is_object()) throw std::invalid_argument(where + ": expected an object");
  c.alpha = scenario::numberOr(j, "alpha", c.alpha, where);
  c.beta = scenario::numberOr(j, "beta", c.beta, where);
  c.max_speed = scenario::numberOr(j, "max_speed", c.max_speed, where);
  c.stale_after = scenario::numberOr(j, "stale_after", c.stale_after, where);
  c.keep_stale = scenario::boolOr(j, "keep_stale", c.keep_stale, where);
  c.reset_after = scenario::numberOr(j, "reset_after", c.reset_after, where);
  c.predict = scenario::numberOr(j, "predict", c.predict, where);
  c.blend = scenario::numberOr(j, "blend", c.blend, where);
  if (!(c.alpha > 0.0 && c.alpha <= 1.0)) throw std::invalid_argument(where + ".alpha: must be in (0, 1]");
  if (!(c.beta >= 0.0 && c.beta < 1.0)) throw std::invalid_argument(where + ".beta: must be in [0, 1)");
  if (!(c.max_speed >= 0.0)) throw std::invalid_argument(where + ".max_speed: must be >= 0");
  if (!(c.stale_after > 0.0)) throw std::invalid_argument(where + ".stale_after: must be > 0");
  if (!(c.reset_after > 0.0)) throw std::invalid_argument(where + ".reset_after: must be > 0");
  if (!(c.predict >= 0.0 && c.predict <= c.stale_after)) throw std::invalid_argument(where + ".predict: must be in [0, stale_after]");
  if (!(c.blend >= 0.0 && c.blend <= 10.0)) throw std::invalid_argument(where + ".blend: must be in [0, 10] s");
  return c;
}

const TrackedObject& ObjectTracker::observe(const std::string& name, const Eigen::Isometry3d& X_WO, double now, double stamp,
                                            bool* appeared) {
  auto [it, inserted] = objects_.try_emplace(name);
  TrackedObject& o = it->second;
  const Eigen::Vector3d p = X_WO.translation();
  const Eigen::Quaterniond q(X_WO.linear());
  const double gap = now - o.last_seen;
  if (appeared) *appeared = inserted || o.stale;
  o.restarted = inserted || o.observations == 0 || gap > config_.reset_after;
  if (o.restarted) {
    o.position = p;
    o.orientation = q;
    o.velocity.setZero();
  } else {
    double dt = stamp - o.last_stamp;
    if (!(dt > 0.0 && dt <= config_.reset_after)) dt = gap;
    if (dt > 1e-6) {
      // Alpha-beta filter: predict with the velocity, correct by the residual.
      const Eigen::Vector3d predicted = o.position + o.velocity * dt;
      const Eigen::Vector3d r = p - predicted;
      o.position = predicted + config_.alpha * r;
      o.velocity += (config_.beta / dt) * r;
      const double speed = o.velocity.norm();
      if (speed > config_.max_speed) o.velocity *= config_.max_speed / speed;
    } else {
      o.position += config_.alpha * (p - o.position);
    }
    Eigen::Quaterniond target = q;
    if (o.orientation.dot(target) < 0.0) target.coeffs() = -target.coeffs();
    o.orientation = o.orientation.slerp(config_.alpha, target).normalized();
  }
  o.last_seen = now;
  o.last_stamp = stamp;
  ++o.observations;
  o.stale = false;
  return o;
}

void ObjectTracker::update(double now, std::vector<std::string>& became_stale) {
  for (auto& [name, o] : objects_)
    if (!o.stale && now - o.last_seen > config_.stale_after) {
      o.stale = true;
      o.velocity.setZero();
      became_stale.push_back(name);
    }
}

void followEstimate(ObjectMotion& m, const TrackedObject& o, double now, double h, const TrackerConfig& config) {
  const double since = now - o.last_seen;
  const bool moving = !o.stale && since < config.predict;
  const Eigen::Vector3d estimate = o.position + o.velocity * std::clamp(since, 0.0, config.predict);
  const Eigen::Vector3d v_estimate = moving ? o.velocity : Eigen::Vector3d::Zero();
  if (!m.valid || config.blend <= 0.0) {
    m.position = estimate;
    m.velocity = v_estimate;
    m.orientation = o.orientation;
    m.valid = true;
    return;
  }
  if (h > 0.0) m.position += m.velocity * h;
  if (o.stale) {
    m.velocity.setZero();
    return;
  }
  // Over a step the remaining correction shrinks by h / blend (at most all of it).
  const double rate = 1.0 / std::max(config.blend, h);
  m.velocity = v_estimate + (estimate - m.position) * rate;
  const double speed = m.velocity.norm();
  if (speed > config.max_speed) m.velocity *= config.max_speed / speed;
  Eigen::Quaterniond target = o.orientation;
  if (m.orientation.dot(target) < 0.0) target.coeffs() = -target.coeffs();
  m.orientation = m.orientation.slerp(std::min(1.0, h * rate), target).normalized();
}

const TrackedObject* ObjectTracker::find(const std::string& name) const {
  const auto it = objects_.find(name);
  return it == objects_.end() ? nullptr : &it->second;
}

}  // namespace capstack::perception
