#include "robot/driver_protocol.hpp"

#include <cmath>
#include <cstring>

namespace capstack::server::driver {
namespace {

// Sequential little-endian reads of one frame; any read past the end sets `failed`.
class Reader {
 public:
  explicit Reader(std::string_view bytes) : p_(bytes.data()), end_(bytes.data() + bytes.size()) {}
  template <class T>
  T get() {
    T v{};
    if (static_cast<std::size_t>(end_ - p_) < sizeof(T)) {
      failed = true;
      p_ = end_;
      return v;
    }
    std::memcpy(&v, p_, sizeof(T));
    p_ += sizeof(T);
    return v;
  }
  std::string_view bytes(std::size_t n) {
    if (static_cast<std::size_t>(end_ - p_) < n) {
      failed = true;
      p_ = end_;
      return {};
    }
    std::string_view s(p_, n);
    p_ += n;
    return s;
  }
  std::size_t left() const { return static_cast<std::size_t>(end_ - p_); }
  bool failed = false;

 private:
  const char* p_;
  const char* end_;
};

template <class T>
void put(std::vector<std::uint8_t>& out, T v) {
  const auto at = out.size();
  out.resize(at + sizeof(T));
  std::memcpy(out.data() + at, &v, sizeof(T));
}

void putBytes(std::vector<std::uint8_t>& out, std::string_view s) { out.insert(out.end(), s.begin(), s.end()); }

void beginFrame(std::vector<std::uint8_t>& out, Type type) {
  out.clear();
  put(out, kMagic);
  put(out, kVersion);
  put(out, static_cast<std::uint16_t>(type));
  put(out, std::uint32_t{0});  // length, set by endFrame
  put(out, std::uint32_t{0});
}

void endFrame(std::vector<std::uint8_t>& out) {
  const auto length = static_cast<std::uint32_t>(out.size());
  std::memcpy(out.data() + 8, &length, sizeof length);
}

constexpr std::size_t kMaxJoints = 4096;
constexpr std::size_t kMeasurementFixed = 8 + 8 + 8 + 4 + 4;

}  // namespace

double MeasurementView::value(const std::uint8_t* array, std::size_t i) {
  double v;
  std::memcpy(&v, array + 8 * i, sizeof v);
  return v;
}

std::size_t commandBytes(std::size_t joints) { return kHeaderBytes + 8 + 8 + 16 * joints; }

std::size_t measurementBytes(std::size_t joints, std::uint32_t fields) {
  const std::size_t arrays = 1 + ((fields & kHasVelocity) ? 1 : 0) + ((fields & kHasEffort) ? 1 : 0);
  return kHeaderBytes + kMeasurementFixed + 8 * joints * arrays;
}

const char* parseHeader(std::string_view frame, Header& h) {
  if (frame.size() < kHeaderBytes) return "short_frame";
  Reader r(frame);
  h.magic = r.get<std::uint32_t>();
  h.version = r.get<std::uint16_t>();
  h.type = static_cast<Type>(r.get<std::uint16_t>());
  h.length = r.get<std::uint32_t>();
  h.reserved = r.get<std::uint32_t>();
  if (h.magic != kMagic) return "bad_magic";
  if (h.version != kVersion) return "unsupported_version";
  if (h.length != frame.size()) return "length_mismatch";
  if (h.reserved != 0) return "reserved_not_zero";
  return nullptr;
}

const char* parseHello(std::string_view frame, Hello& hello) {
  Reader r(frame.substr(kHeaderBytes));
  const auto token_bytes = r.get<std::uint32_t>();
  hello.token = std::string(r.bytes(token_bytes));
  hello.rate = r.get<double>();
  const auto joints = r.get<std::uint32_t>();
  if (r.failed) return "truncated";
  if (!std::isfinite(hello.rate) || hello.rate <= 0.0) return "bad_rate";
  if (joints > kMaxJoints) return "too_many_joints";
  hello.joints.clear();
  for (std::uint32_t k = 0; k < joints; ++k) {
    const auto n = r.get<std::uint16_t>();
    const std::string_view name = r.bytes(n);
    if (r.failed) return "truncated";
    if (name.empty()) return "empty_joint_name";
    hello.joints.emplace_back(name);
  }
  if (r.left() != 0) return "trailing_bytes";
  return nullptr;
}

const char* parseMeasurement(std::string_view frame, std::size_t joints, MeasurementView& m) {
  if (frame.size() < kHeaderBytes + kMeasurementFixed) return "wrong_size";
  Reader r(frame.substr(kHeaderBytes));
  m.sequence = r.get<std::uint64_t>();
  m.stamp = r.get<double>();
  m.command_sequence = r.get<std::uint64_t>();
  m.status = r.get<std::uint32_t>();
  m.fields = r.get<std::uint32_t>();
  if ((m.fields & ~(kHasVelocity | kHasEffort)) != 0) return "unknown_fields";
  if (frame.size() != measurementBytes(joints, m.fields)) return "wrong_size";
  const auto* base = reinterpret_cast<const std::uint8_t*>(frame.data()) + kHeaderBytes + kMeasurementFixed;
  m.q = base;
  base += 8 * joints;
  m.qdot = (m.fields & kHasVelocity) ? base : nullptr;
  if (m.qdot) base += 8 * joints;
  m.effort = (m.fields & kHasEffort) ? base : nullptr;
  return nullptr;
}

void encodeHello(std::vector<std::uint8_t>& out, const Hello& hello) {
  beginFrame(out, Type::Hello);
  put(out, static_cast<std::uint32_t>(hello.token.size()));
  putBytes(out, hello.token);
  put(out, hello.rate);
  put(out, static_cast<std::uint32_t>(hello.joints.size()));
  for (const auto& j : hello.joints) {
    put(out, static_cast<std::uint16_t>(j.size()));
    putBytes(out, j);
  }
  endFrame(out);
}

void encodeWelcome(std::vector<std::uint8_t>& out, double control_rate, double stale_timeout, std::uint32_t joints) {
  beginFrame(out, Type::Welcome);
  put(out, control_rate);
  put(out, stale_timeout);
  put(out, joints);
  put(out, std::uint32_t{0});
  endFrame(out);
}

void encodeNotice(std::vector<std::uint8_t>& out, Type type, std::string_view reason, std::string_view message) {
  beginFrame(out, type);
  put(out, static_cast<std::uint16_t>(reason.size()));
  putBytes(out, reason);
  put(out, static_cast<std::uint32_t>(message.size()));
  putBytes(out, message);
  endFrame(out);
}

void encodeCommand(std::vector<std::uint8_t>& out, std::uint64_t sequence, double stamp, const double* q, const double* qdot,
                   const std::vector<int>& order) {
  const std::size_t n = order.size();
  out.resize(commandBytes(n));  // no reallocation once sized
  std::uint8_t* p = out.data();
  const Header h{kMagic, kVersion, Type::Command, static_cast<std::uint32_t>(out.size()), 0};
  std::memcpy(p, &h.magic, 4);
  std::memcpy(p + 4, &h.version, 2);
  const auto type = static_cast<std::uint16_t>(h.type);
  std::memcpy(p + 6, &type, 2);
  std::memcpy(p + 8, &h.length, 4);
  std::memcpy(p + 12, &h.reserved, 4);
  p += kHeaderBytes;
  std::memcpy(p, &sequence, 8);
  std::memcpy(p + 8, &stamp, 8);
  p += 16;
  for (std::size_t k = 0; k < n; ++k) std::memcpy(p + 8 * k, q + order[k], 8);
  p += 8 * n;
  for (std::size_t k = 0; k < n; ++k) std::memcpy(p + 8 * k, qdot + order[k], 8);
}

void encodeMeasurement(std::vector<std::uint8_t>& out, std::uint64_t sequence, double stamp, std::uint64_t command_sequence,
                       std::uint32_t status, const std::vector<double>& q, const std::vector<double>* qdot,
                       const std::vector<double>* effort) {
  beginFrame(out, Type::Measurement);
  put(out, sequence);
  put(out, stamp);
  put(out, command_sequence);
  put(out, status);
  put(out, (qdot ? kHasVelocity : 0u) | (effort ? kHasEffort : 0u));
  for (const auto* a : {&q, qdot, effort})
    if (a)
      for (double v : *a) put(out, v);
  endFrame(out);
}

}  // namespace capstack::server::driver
