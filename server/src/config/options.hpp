#pragma once
// Server options: defaults, a JSON config file (--config) and command-line flags, in that order
// of precedence (docs/server.md).

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace capstack::server {

struct ServerOptions {
  std::string scenario;  // default: <source dir>/models/reemh/scenario.json
  // --urdf FILE [--srdf FILE] [--capsules FILE] [--tips L,L] [--group-state NAME] [--package NAME=DIR]...: a scenario
  // generated in memory as capstack-init writes it (docs/robots.md), instead of --scenario.
  std::string urdf, srdf, capsules, group_state;
  std::vector<std::string> tips;
  std::vector<std::pair<std::string, std::string>> packages;
  std::string bind = "127.0.0.1";
  std::uint16_t port = 8080;  // 0: any free port (printed)
  double rate = 500.0;        // control rate [Hz]
  double stream_rate = 60.0;  // state frames [Hz]
  std::string token;          // operator token; empty: none required
  std::vector<std::string> allow_origins;
  std::string web_root;       // default: <source dir>/web/dist if it exists, else <source dir>/web
  std::size_t max_message_bytes = 65536;
  double lease_timeout = 0.2;             // [s]
  double max_commands_per_second = 500.0; // per client; bursts of twice that
  std::size_t max_queued_messages = 256;  // per client: acks, errors and events waiting to be sent
  int io_threads = 0;  // 0: one per CPU left to them by --control-cpu, at most 4
  double spin = 100e-6;       // control loop: spin this long before each deadline [s] (0: sleep only)
  int realtime_priority = 0;  // control loop: SCHED_FIFO priority (1..99), 0: normal policy
  double slice = 100e-6;      // control loop under the normal policy: scheduler time slice [s] (0: the kernel's)
  // The control loop's CPU; the server's other threads stay off it. kAutoCpu: the last CPU the
  // process may use when it may use two or more, else none; kNoCpu: no pinning.
  static constexpr int kAutoCpu = -2, kNoCpu = -1;
  int control_cpu = kNoCpu;
  bool publisher_on_control_cpu = true;  // the publisher thread shares the control loop's CPU
  // Marker perception (docs/markers.md).
  std::size_t max_image_bytes = 8 * 1024 * 1024;  // a posted camera image
  std::string camera_source;  // --camera: a V4L2 device (number or /dev/videoN) or a video file
  std::string camera_name;    // --camera-name: the scenario camera it is; default the first one
  std::string record;  // --record FILE: accepted input streams as a JSON-lines recording
  // HTTPS/WSS (docs/server.md, "HTTPS"): a certificate and key (PEM), or a self-signed pair made
  // once under <state_dir>/tls. Either way the port serves TLS only.
  std::string tls_cert, tls_key;
  bool tls_self_signed = false;
  std::string state_dir;  // default: $XDG_STATE_HOME/capstack, else ~/.local/state/capstack
  bool tls() const { return tls_self_signed || !tls_cert.empty(); }
  // Robot backend (docs/configuration.md, "Robot backends"): empty = the scenario's robot.backend.
  std::string backend;     // --backend kinematic|mujoco|driver
  std::string write_mjcf;  // --write-mjcf FILE: the mujoco backend's generated MJCF
  // The driver backend's token (docs/driver.md): overrides the scenario's robot.driver.token.
  std::string driver_token;
  bool driver_token_set = false;
  double measurement_timeout = 0.0;  // --measurement-timeout [s]; 0: the scenario's (default 0.05)
};

// Throws std::invalid_argument with a message naming the flag or config key. Sets `help` for
// --help (the caller prints usage()).
ServerOptions parseOptions(int argc, char** argv, bool& help);
std::string usage(const char* argv0);

}  // namespace capstack::server
