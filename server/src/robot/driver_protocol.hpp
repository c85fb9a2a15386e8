#pragma once
// The wire format of the driver protocol, WebSocket subprotocol `capstack.driver.v1`
// (docs/driver.md): binary frames, little-endian, each starting with a 16-byte header
//   u32 magic "CSDR" | u16 version 1 | u16 type | u32 length (of the whole frame) | u32 reserved 0.
// Encoders write into caller-owned buffers; decoders read views of the received bytes and return
// nullptr, or the reason code of a rejection (the `reason` of the driver_frame_rejected event).

#include <bit>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace capstack::server::driver {

static_assert(std::endian::native == std::endian::little, "the driver protocol is little-endian, as is this host's memory");

inline constexpr std::string_view kSubprotocol = "capstack.driver.v1";
inline constexpr std::uint32_t kMagic = 0x52445343;  // the bytes 'C' 'S' 'D' 'R'
inline constexpr std::uint16_t kVersion = 1;
inline constexpr std::size_t kHeaderBytes = 16;
inline constexpr std::size_t kMaxHelloBytes = 64 * 1024;

enum class Type : std::uint16_t { Hello = 1, Welcome = 2, Refuse = 3, Command = 4, Measurement = 5, Reject = 6 };

// Measurement.fields: which optional arrays follow q.
inline constexpr std::uint32_t kHasVelocity = 1u << 0, kHasEffort = 1u << 1;
// Measurement.status: the driver's own state. Either bit holds the robot (a robot fault).
inline constexpr std::uint32_t kStatusFault = 1u << 0, kStatusEStop = 1u << 1;

struct Header {
  std::uint32_t magic = kMagic;
  std::uint16_t version = kVersion;
  Type type = Type::Hello;
  std::uint32_t length = 0;
  std::uint32_t reserved = 0;
};

struct Hello {
  std::string token;
  double rate = 0.0;  // [Hz] how often the driver sends measurements
  std::vector<std::string> joints;
};

// A measurement as received: q, q̇ and effort point into the frame (8-byte little-endian doubles,
// possibly unaligned: read them with value()).
struct MeasurementView {
  std::uint64_t sequence = 0;
  double stamp = 0.0;  // the driver's clock [s]
  std::uint64_t command_sequence = 0;  // the newest command the driver had applied (0: none yet)
  std::uint32_t status = 0, fields = 0;
  const std::uint8_t* q = nullptr;
  const std::uint8_t* qdot = nullptr;
  const std::uint8_t* effort = nullptr;
  static double value(const std::uint8_t* array, std::size_t i);
};

std::size_t commandBytes(std::size_t joints);
std::size_t measurementBytes(std::size_t joints, std::uint32_t fields);

// "short_frame", "bad_magic", "unsupported_version", "length_mismatch", "reserved_not_zero".
const char* parseHeader(std::string_view frame, Header& header);
// The frame after its header was checked. "truncated", "trailing_bytes", "bad_rate", "too_many_joints", "empty_joint_name".
const char* parseHello(std::string_view frame, Hello& hello);
// "wrong_size" (for `joints` and the frame's fields), "unknown_fields".
const char* parseMeasurement(std::string_view frame, std::size_t joints, MeasurementView& m);

// Writers append to `out` (cleared first).
void encodeHello(std::vector<std::uint8_t>& out, const Hello& hello);
void encodeWelcome(std::vector<std::uint8_t>& out, double control_rate, double stale_timeout, std::uint32_t joints);
// Refuse (handshake) and Reject (a frame): a reason code and a human-readable message.
void encodeNotice(std::vector<std::uint8_t>& out, Type type, std::string_view reason, std::string_view message);
// In place, without allocating when `out` already has commandBytes(order.size()) bytes: q and
// q̇ in the driver's joint order, order[k] the model index of the driver's joint k.
void encodeCommand(std::vector<std::uint8_t>& out, std::uint64_t sequence, double stamp, const double* q, const double* qdot,
                   const std::vector<int>& order);
void encodeMeasurement(std::vector<std::uint8_t>& out, std::uint64_t sequence, double stamp, std::uint64_t command_sequence,
                       std::uint32_t status, const std::vector<double>& q, const std::vector<double>* qdot,
                       const std::vector<double>* effort);

}  // namespace capstack::server::driver
