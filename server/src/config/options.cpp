#include "config/options.hpp"

#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <stdexcept>

#ifndef CAPSTACK_SOURCE_DIR
#define CAPSTACK_SOURCE_DIR "."
#endif

namespace capstack::server {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

double positive(const std::string& what, double v, double max) {
  if (!std::isfinite(v) || v <= 0.0 || v > max)
    throw std::invalid_argument(what + ": must be in (0, " + std::to_string(static_cast<long long>(max)) + "]");
  return v;
}

double parseNumber(const std::string& what, const std::string& text) {
  std::size_t used = 0;
  double v = 0.0;
  try {
    v = std::stod(text, &used);
  } catch (const std::exception&) {
    throw std::invalid_argument(what + ": expected a number, got '" + text + "'");
  }
  if (used != text.size()) throw std::invalid_argument(what + ": expected a number, got '" + text + "'");
  return v;
}

void set(ServerOptions& o, const std::string& key, const std::string& value) {
  const std::string what = "--" + key;
  if (key == "scenario") o.scenario = value;
  else if (key == "urdf" || key == "srdf" || key == "capsules" || key == "group-state") {
    if (value.empty()) throw std::invalid_argument(what + ": expected a " + (key == "group-state" ? "name" : "file name"));
    (key == "urdf" ? o.urdf : key == "srdf" ? o.srdf : key == "capsules" ? o.capsules : o.group_state) = value;
  } else if (key == "tips") {
    o.tips.clear();
    for (std::size_t at = 0; at <= value.size();) {
      const std::size_t comma = std::min(value.find(',', at), value.size());
      if (comma == at) throw std::invalid_argument(what + ": expected LINK[,LINK...], got '" + value + "'");
      o.tips.push_back(value.substr(at, comma - at));
      at = comma + 1;
    }
  } else if (key == "package") {
    const std::size_t eq = value.find('=');
    if (eq == std::string::npos || eq == 0 || eq + 1 == value.size())
      throw std::invalid_argument(what + ": expected NAME=DIR, got '" + value + "'");
    o.packages.emplace_back(value.substr(0, eq), value.substr(eq + 1));
  }
  else if (key == "bind") o.bind = value;
  else if (key == "port") {
    const double p = parseNumber(what, value);
    if (p < 0 || p > 65535 || p != std::floor(p)) throw std::invalid_argument(what + ": must be an integer in [0, 65535]");
    o.port = static_cast<std::uint16_t>(p);
  } else if (key == "rate") o.rate = positive(what, parseNumber(what, value), 10000);
  else if (key == "stream-rate") o.stream_rate = positive(what, parseNumber(what, value), 1000);
  else if (key == "token") o.token = value;
  else if (key == "allow-origin") o.allow_origins.push_back(value);
  else if (key == "web-root") o.web_root = value;
  else if (key == "max-message-bytes") {
    const double v = positive(what, parseNumber(what, value), 64.0 * 1024 * 1024);
    if (v < 256) throw std::invalid_argument(what + ": must be at least 256");
    o.max_message_bytes = static_cast<std::size_t>(v);
  } else if (key == "lease-timeout") o.lease_timeout = positive(what, parseNumber(what, value), 3600);
  else if (key == "max-commands-per-second") o.max_commands_per_second = positive(what, parseNumber(what, value), 1e6);
  else if (key == "max-queued-messages") {
    const double v = positive(what, parseNumber(what, value), 1e6);
    if (v < 16) throw std::invalid_argument(what + ": must be at least 16");
    o.max_queued_messages = static_cast<std::size_t>(v);
  } else if (key == "record") {
    if (value.empty()) throw std::invalid_argument(what + ": expected a file name");
    o.record = value;
  } else if (key == "io-threads") {
    if (value == "auto") o.io_threads = 0;
    else o.io_threads = static_cast<int>(positive(what, parseNumber(what, value), 64));
  }
  else if (key == "spin-us") {
    const double v = parseNumber(what, value);
    if (!(v >= 0 && v <= 1000)) throw std::invalid_argument(what + ": must be in [0, 1000] microseconds");
    o.spin = v * 1e-6;
  } else if (key == "realtime-priority") {
    const double v = parseNumber(what, value);
    if (!(v >= 0 && v <= 99) || v != std::floor(v)) throw std::invalid_argument(what + ": must be an integer in [0, 99]");
    o.realtime_priority = static_cast<int>(v);
  } else if (key == "slice-us") {
    const double v = parseNumber(what, value);
    if (!(v == 0 || (v >= 100 && v <= 100000))) throw std::invalid_argument(what + ": must be 0 or in [100, 100000] microseconds");
    o.slice = v * 1e-6;
  }
  else if (key == "control-cpu") {
    if (value == "auto") o.control_cpu = ServerOptions::kAutoCpu;
    else if (value == "none") o.control_cpu = ServerOptions::kNoCpu;
    else {
      if (value.empty() || value.find_first_not_of("0123456789") != std::string::npos)
        throw std::invalid_argument(what + ": must be auto, none or a CPU number, got '" + value + "'");
      const double v = parseNumber(what, value);
      if (!(v >= 0 && v < 1024)) throw std::invalid_argument(what + ": must be auto, none or a CPU number below 1024");
      o.control_cpu = static_cast<int>(v);
    }
  }
  else if (key == "publisher-cpu") {
    if (value == "control") o.publisher_on_control_cpu = true;
    else if (value == "others") o.publisher_on_control_cpu = false;
    else throw std::invalid_argument(what + ": must be control or others");
  }
  else if (key == "max-image-bytes") {
    const double v = positive(what, parseNumber(what, value), 256.0 * 1024 * 1024);
    if (v < 1024) throw std::invalid_argument(what + ": must be at least 1024");
    o.max_image_bytes = static_cast<std::size_t>(v);
  } else if (key == "camera") o.camera_source = value;
  else if (key == "camera-name") o.camera_name = value;
  else if (key == "tls-cert" || key == "tls-key" || key == "state-dir") {
    if (value.empty()) throw std::invalid_argument(what + ": expected a path");
    (key == "tls-cert" ? o.tls_cert : key == "tls-key" ? o.tls_key : o.state_dir) = value;
  } else if (key == "tls-self-signed") {
    if (value == "true" || value == "1") o.tls_self_signed = true;
    else if (value == "false" || value == "0") o.tls_self_signed = false;
    else throw std::invalid_argument(what + ": true or false (or the flag alone)");
  }
  else if (key == "backend") {
    if (value != "kinematic" && value != "mujoco" && value != "driver")
      throw std::invalid_argument(what + ": must be kinematic, mujoco or driver, got '" + value + "'");
    o.backend = value;
  } else if (key == "driver-token") {
    o.driver_token = value;
    o.driver_token_set = true;
  } else if (key == "measurement-timeout") {
    const double v = parseNumber(what, value);
    if (!(v > 0.0 && v <= 10.0)) throw std::invalid_argument(what + ": must be in (0, 10] seconds");
    o.measurement_timeout = v;
  } else if (key == "write-mjcf") {
    if (value.empty()) throw std::invalid_argument(what + ": expected a file name");
    o.write_mjcf = value;
  }
  else throw std::invalid_argument("unknown option --" + key + " (see --help)");
}

std::string scalarText(const std::string& key, const json& v) {
  if (v.is_string()) return v.get<std::string>();
  if (v.is_boolean()) return v.get<bool>() ? "true" : "false";
  if (v.is_number()) return v.dump();
  throw std::invalid_argument("config key '" + key + "': expected a string or a number");
}

void loadConfig(ServerOptions& o, const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::invalid_argument("--config: cannot open '" + path + "'");
  json doc;
  try {
    doc = json::parse(in);
  } catch (const json::exception& e) {
    throw std::invalid_argument("--config '" + path + "': " + e.what());
  }
  if (!doc.is_object()) throw std::invalid_argument("--config '" + path + "': expected a JSON object");
  const fs::path base = fs::path(path).parent_path();
  for (const auto& [k, v] : doc.items()) {
    std::string key = k;
    for (char& ch : key)
      if (ch == '_') ch = '-';
    if (key == "allow-origins" || key == "allow-origin") {
      if (!v.is_array()) throw std::invalid_argument("config key '" + k + "': expected an array of strings");
      for (const auto& item : v) set(o, "allow-origin", scalarText(k, item));
    } else if (key == "scenario" || key == "urdf" || key == "srdf" || key == "capsules" || key == "web-root" || key == "tls-cert" || key == "tls-key" || key == "state-dir") {
      // Relative paths in the config file are relative to the file.
      fs::path p = scalarText(k, v);
      set(o, key, (p.is_relative() ? base / p : p).string());
    } else {
      set(o, key, scalarText(k, v));
    }
  }
}

}  // namespace

std::string usage(const char* argv0) {
  return std::string("usage: ") + argv0 +
         " [--config FILE] [--scenario FILE | --urdf FILE [--srdf FILE] [--capsules FILE] [--tips LINK,LINK]\n"
         "       [--group-state NAME] [--package NAME=DIR]...] [--bind ADDR] [--port N] [--rate HZ] [--stream-rate HZ]\n"
         "       [--token TOKEN] [--allow-origin ORIGIN]... [--web-root DIR] [--max-message-bytes N]\n"
         "       [--lease-timeout S] [--max-commands-per-second N] [--max-queued-messages N] [--io-threads N]\n"
         "       [--spin-us N] [--slice-us N] [--realtime-priority P] [--control-cpu auto|none|N]\n"
         "       [--publisher-cpu control|others] [--record FILE]\n"
         "       [--max-image-bytes N] [--camera DEVICE|FILE] [--camera-name NAME]\n"
         "       [--tls-cert FILE --tls-key FILE | --tls-self-signed [--state-dir DIR]]\n"
         "       [--backend kinematic|mujoco|driver] [--write-mjcf FILE] [--driver-token TOKEN]\n"
         "       [--measurement-timeout S]\n"
         "Flags also accept --flag=value. See docs/server.md.\n";
}

ServerOptions parseOptions(int argc, char** argv, bool& help) {
  help = false;
  std::vector<std::pair<std::string, std::string>> flags;
  std::string config;
  for (int i = 1; i < argc; ++i) {
    std::string arg = argv[i];
    if (arg == "--help" || arg == "-h") {
      help = true;
      return {};
    }
    if (arg.rfind("--", 0) != 0) throw std::invalid_argument("unexpected argument '" + arg + "' (see --help)");
    arg = arg.substr(2);
    std::string value;
    if (const auto eq = arg.find('='); eq != std::string::npos) {
      value = arg.substr(eq + 1);
      arg = arg.substr(0, eq);
    } else if (arg == "tls-self-signed") {
      value = "true";  // the one flag without a value
    } else {
      if (i + 1 >= argc) throw std::invalid_argument("--" + arg + ": missing value");
      value = argv[++i];
    }
    if (arg == "config") config = value;
    else flags.emplace_back(arg, value);
  }
  ServerOptions o;
  if (!config.empty()) loadConfig(o, config);
  bool origins_from_flags = false;
  for (const auto& [k, v] : flags) {
    if (k == "allow-origin" && !origins_from_flags) {
      o.allow_origins.clear();  // flags replace the config file's list
      origins_from_flags = true;
    }
    set(o, k, v);
  }
  const fs::path source = CAPSTACK_SOURCE_DIR;
  if (!o.urdf.empty() && !o.scenario.empty()) throw std::invalid_argument("--urdf: not together with --scenario");
  if (o.urdf.empty() && (!o.srdf.empty() || !o.capsules.empty() || !o.tips.empty() || !o.group_state.empty() || !o.packages.empty()))
    throw std::invalid_argument("--srdf, --capsules, --tips, --group-state and --package go with --urdf");
  if (o.scenario.empty() && o.urdf.empty()) o.scenario = (source / "models/reemh/scenario.json").string();
  if (o.web_root.empty()) o.web_root = fs::is_directory(source / "web/dist") ? (source / "web/dist").string() : (source / "web").string();
  // A relative path that does not exist from the working directory is taken from the source tree.
  for (std::string* p : {&o.scenario, &o.web_root})
    if (!p->empty() && fs::path(*p).is_relative() && !fs::exists(*p) && fs::exists(source / *p)) *p = (source / *p).string();
  if (o.stream_rate > o.rate) throw std::invalid_argument("--stream-rate must not exceed --rate");
  if (o.tls_self_signed && (!o.tls_cert.empty() || !o.tls_key.empty()))
    throw std::invalid_argument("--tls-self-signed: not together with --tls-cert/--tls-key");
  if (o.tls_cert.empty() != o.tls_key.empty()) throw std::invalid_argument("--tls-cert and --tls-key: give both");
  return o;
}

}  // namespace capstack::server
