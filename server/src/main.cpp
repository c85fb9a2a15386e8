// capstack-server: the teleoperation server. Loads a scenario, runs the control loop on its own
// thread and serves the dashboard, the HTTP API and the WebSocket API (docs/server.md).
#include "config/options.hpp"
#include "loop/control_loop.hpp"
#include "net/hub.hpp"
#include "net/listener.hpp"
#include "net/static_files.hpp"
#include "net/tls.hpp"
#include "perception/camera_capture.hpp"
#include "perception/marker_worker.hpp"

#include "capstack/perception/perception_config.hpp"
#include "record/recorder.hpp"
#include "robot/backend.hpp"

#include "capstack/scenario/robot_init.hpp"
#include "capstack/scenario/scenario.hpp"

#include <boost/asio/io_context.hpp>
#include <boost/asio/signal_set.hpp>
#include <boost/asio/steady_timer.hpp>

#include <pthread.h>
#include <sched.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

using namespace capstack;
using namespace capstack::server;
namespace net = boost::asio;

namespace {

// --control-cpu: resolves the CPU the control loop is pinned to (-1: none) and moves the calling
// thread, and so every thread it starts later, off it. Called before any other thread exists.
int placeThreads(int requested) {
  cpu_set_t allowed;
  CPU_ZERO(&allowed);
  if (requested == ServerOptions::kNoCpu || sched_getaffinity(0, sizeof allowed, &allowed) != 0) return -1;
  int cpu = requested;
  if (cpu == ServerOptions::kAutoCpu) {
    if (CPU_COUNT(&allowed) < 2) return -1;
    for (int c = 0; c < CPU_SETSIZE; ++c)
      if (CPU_ISSET(c, &allowed)) cpu = c;
  }
  if (cpu >= CPU_SETSIZE || !CPU_ISSET(cpu, &allowed))
    throw std::invalid_argument("--control-cpu: CPU " + std::to_string(cpu) + " is not available to this process");
  if (CPU_COUNT(&allowed) < 2) return cpu;  // the only CPU: everything shares it
  cpu_set_t rest = allowed;
  CPU_CLR(cpu, &rest);
  if (sched_setaffinity(0, sizeof rest, &rest) != 0) return -1;
  return cpu;
}

}  // namespace

int main(int argc, char** argv) {
  std::setvbuf(stdout, nullptr, _IOLBF, 0);
  ServerOptions options;
  try {
    bool help = false;
    options = parseOptions(argc, argv, help);
    if (help) {
      std::fputs(usage(argv[0]).c_str(), stdout);
      return 0;
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "capstack-server: %s\n%s", e.what(), usage(argv[0]).c_str());
    return 2;
  }
  try {
    const int control_cpu = placeThreads(options.control_cpu);
    if (options.io_threads == 0) {
      cpu_set_t mine;
      CPU_ZERO(&mine);
      options.io_threads = sched_getaffinity(0, sizeof mine, &mine) == 0 ? std::clamp(CPU_COUNT(&mine), 1, 4) : 2;
    }
    // TLS first: a bad certificate is a startup error before anything runs.
    std::shared_ptr<net::ssl::context> tls;
    std::string tls_cert = options.tls_cert;
    if (options.tls_self_signed) {
      const auto made = ensureSelfSignedCertificate(options.state_dir.empty() ? defaultStateDir() : options.state_dir,
                                                    [&] { auto h = lanAddresses(); h.push_back(options.bind); return h; }());
      std::printf("  TLS: %s self-signed certificate %s\n", made.created ? "created a" : "reusing the", made.cert_file.c_str());
      tls = makeTlsContext(made.cert_file, made.key_file);
      tls_cert = made.cert_file;
    } else if (!options.tls_cert.empty()) {
      tls = makeTlsContext(options.tls_cert, options.tls_key);
      std::printf("  TLS: certificate %s\n", options.tls_cert.c_str());
    }
    if (tls) std::printf("  TLS certificate SHA-256 fingerprint: %s\n", certificateFingerprint(tls_cert).c_str());
    // --urdf: the scenario capstack-init would write, generated in memory (same loader from there).
    std::vector<std::string> init_notes;
    const scenario::Scenario scenario = [&] {
      if (options.urdf.empty()) return scenario::loadScenario(options.scenario);
      scenario::InitOptions init;
      init.srdf = options.srdf;
      init.capsules = options.capsules;
      init.tips = options.tips;
      init.group_state = options.group_state;
      for (const auto& [name, dir] : options.packages) init.packages[name] = dir;
      const scenario::InitResult made = scenario::initScenario(options.urdf, init);
      init_notes = made.notes;
      std::string tips;
      for (const auto& t : made.tips) tips += (tips.empty() ? "" : ", ") + t;
      init_notes.insert(init_notes.begin(), "generated scenario: pose tasks on " + (tips.empty() ? std::string("no tip") : tips) + " (" +
                                                made.tips_from + "), home " + made.home_from);
      const std::string virtual_path = (std::filesystem::path(options.urdf).parent_path() /
                                        (std::filesystem::path(options.urdf).stem().string() + ".scenario.json (generated)")).string();
      return scenario::parseScenario(made.scenario, virtual_path);
    }();
    auto controller = scenario::buildController(scenario);
    const auto& cm = controller->collisions();
    std::printf("capstack-server: scenario '%s' (%s)\n", scenario.name.c_str(),
                options.urdf.empty() ? options.scenario.c_str() : ("generated from " + options.urdf).c_str());
    std::printf("  robot '%s': %d joints, %zu links, %zu capsules\n", scenario.model.name.c_str(), scenario.model.nq,
                scenario.model.links.size(), cm.capsules().size());
    std::printf("  collision pairs: %d self, %d object (%zu object slots)\n", cm.selfPairCount(),
                cm.pairCount() - cm.selfPairCount(), cm.objects().size());
    for (int l = 0; l < controller->stack().levelCount(); ++l)
      for (const auto& t : controller->stack().level(l)) std::printf("  stack level %d: %s (%s)\n", l, t->name().c_str(), t->kind());
    for (const auto& n : init_notes) std::printf("  note: %s\n", n.c_str());
    for (const auto& n : scenario.notes)  // a note that is a warning says so itself
      std::printf("  %s%s\n", n.starts_with("warning: ") ? "" : "note: ", n.c_str());

    Metrics metrics;
    metrics.configured_rate = options.rate;
    LoopOptions lo;
    lo.rate = options.rate;
    lo.stream_rate = options.stream_rate;
    lo.lease_timeout = options.lease_timeout;
    lo.spin_seconds = std::min(options.spin, 0.5 / options.rate);
    lo.realtime_priority = options.realtime_priority;
    lo.slice_seconds = options.slice;
    lo.cpu = control_cpu;
    lo.token_required = !options.token.empty();
    lo.token = options.token;
    std::unique_ptr<Recorder> recorder;
    if (!options.record.empty()) {
      recorder = std::make_unique<Recorder>(options.record, "capstack-server --record, scenario '" + scenario.name + "'");
      lo.recorder = recorder.get();
      std::printf("  recording accepted input streams to %s\n", options.record.c_str());
    }
    BackendConfig backend = options.urdf.empty() ? loadBackendConfig(options.scenario) : BackendConfig{};
    const std::string backend_name = options.backend.empty() ? backend.backend : options.backend;
    if (options.driver_token_set) backend.driver.token = options.driver_token;
    if (options.measurement_timeout > 0.0) backend.measurement_timeout = options.measurement_timeout;
    std::unique_ptr<Robot> robot = makeRobot(backend_name, backend, *controller, 1.0 / options.rate);
    lo.measurement = backend.limits;
    lo.grippers = options.urdf.empty() ? loadGripperSetup(scenario) : GripperSetup{};  // a generated scenario has none
    for (const auto& g : lo.grippers)
      std::printf("  gripper of '%s': %zu joint%s through posture task '%s'\n", g.hand.c_str(), g.joints.size(),
                  g.joints.size() == 1 ? "" : "s", g.posture.c_str());
    lo.measurement_timeout = backend.measurement_timeout;
    std::shared_ptr<DriverLink> driver_link;
    if (const auto* d = dynamic_cast<const DriverRobot*>(robot.get())) {
      driver_link = d->link();
      std::printf("  driver backend: WebSocket /ws, subprotocol capstack.driver.v1; measurement timeout %.0f ms; driver token %s\n",
                  backend.measurement_timeout * 1e3, backend.driver.token.empty() ? "not required" : "required");
      if (backend.driver.token.empty())
        std::printf("  warning: any client may connect as the robot's driver: set robot.driver.token or --driver-token\n");
      std::printf("  the robot holds until a driver connects and release_estop acknowledges it (docs/driver.md)\n");
    }
    if (!options.write_mjcf.empty()) {
      const auto* mj = dynamic_cast<const MujocoRobot*>(robot.get());
      if (mj == nullptr) throw std::invalid_argument("--write-mjcf: needs the mujoco backend (--backend mujoco)");
      std::ofstream out(options.write_mjcf);
      if (!(out << mj->mjcf())) throw std::invalid_argument("--write-mjcf: cannot write '" + options.write_mjcf + "'");
      std::printf("  MJCF written to %s\n", options.write_mjcf.c_str());
    }
    std::printf("  robot backend %s: %s; control %.0f Hz, stream %.0f Hz, lease %.3f s, operator token %s\n",
                backend_name.c_str(), robot->name().c_str(), options.rate, options.stream_rate, options.lease_timeout,
                options.token.empty() ? "not required" : "required");
    if (control_cpu >= 0)
      std::printf("  control loop%s on CPU %d, the server's other threads off it; %d io thread%s\n",
                  options.publisher_on_control_cpu ? " and publisher" : "", control_cpu, options.io_threads,
                  options.io_threads == 1 ? "" : "s");
    ControlLoop loop(scenario, std::move(controller), std::move(robot), lo, metrics);

    // Marker perception: cameras and the object map from the scenario (docs/markers.md).
    const perception::PerceptionConfig perception =
        options.urdf.empty() ? perception::loadPerceptionConfig(options.scenario, scenario.model) : perception::PerceptionConfig{};
    loop.setPerception(&perception);
    std::unique_ptr<MarkerWorker> markers;
    std::unique_ptr<CameraCapture> capture;
    if (!perception.empty()) {
      markers = std::make_unique<MarkerWorker>(perception, loop, metrics);
      for (const auto& c : perception.cameras)
        std::printf("  camera '%s': %dx%d, f = %.0f px, %s\n", c.name.c_str(), c.width, c.height, c.K.fx,
                    c.link.empty() ? "fixed in the world" : ("on link " + c.link).c_str());
      std::printf("  object map: %zu objects, tag family %s\n", perception.objects.size(), perception.detector.family.c_str());
      if (!options.camera_source.empty()) {
        const std::string name = options.camera_name.empty() ? perception.cameras.front().name : options.camera_name;
        if (!perception.camera(name)) throw std::invalid_argument("--camera-name: no camera '" + name + "' in the scenario");
        capture = std::make_unique<CameraCapture>(options.camera_source, name, *markers);
      }
    } else if (!options.camera_source.empty()) {
      throw std::invalid_argument("--camera: the scenario has no perception.cameras");
    }

    // The hub outlives the io_context: destroying the context destroys pending handlers, which
    // may hold the last reference to a session, whose destructor unregisters from the hub.
    Hub hub(loop, metrics, options);
    hub.setMarkers(markers.get());
    hub.setDriver(driver_link);
    net::io_context ioc(options.io_threads);
    // Declared after the io_context: stops the publisher (which posts to the sessions' strands)
    // before the context goes, also when startup fails after the publisher has started.
    struct PublisherGuard {
      Hub& hub;
      ~PublisherGuard() { hub.stopPublisher(); }
    } publisher_guard{hub};
    const auto address = net::ip::make_address(options.bind);
    auto listener = std::make_shared<Listener>(ioc, net::ip::tcp::endpoint(address, options.port), hub, tls);
    const auto endpoint = listener->endpoint();

    loop.start();
    if (markers) markers->start();
    if (capture) capture->start();
    hub.startPublisher(ioc, options.publisher_on_control_cpu ? control_cpu : -1);
    listener->run();
    std::printf("  web root: %s\n", options.web_root.c_str());
    if (const auto missing = missingDashboardAssets(options.web_root); !missing.empty()) {
      std::string list;
      for (const auto& m : missing) list += (list.empty() ? "" : ", ") + m;
      std::fprintf(stderr, "capstack-server: the dashboard cannot run, missing under the web root: %s\n"
                   "  run: %s   (fetches the dashboard's npm modules; the API works without them)\n",
                   list.c_str(), dashboardPrepareCommand(options.web_root).c_str());
    }
    const std::string host = endpoint.address().is_v6() ? "[" + endpoint.address().to_string() + "]" : endpoint.address().to_string();
    const char* scheme = tls ? "https" : "http";
    std::printf("capstack-server: listening on %s://%s:%u/ (WebSocket %s://%s:%u/ws)\n", scheme, host.c_str(), endpoint.port(),
                tls ? "wss" : "ws", host.c_str(), endpoint.port());
    if (tls && endpoint.address().is_unspecified())
      for (const auto& a : lanAddresses()) std::printf("  open https://%s:%u/ on the LAN (a headset: docs/xr.md)\n", a.c_str(), endpoint.port());

    // Shutdown: close every WebSocket with a close frame, then stop once they are gone (or after
    // a grace period for clients that do not answer).
    net::signal_set signals(ioc, SIGINT, SIGTERM);
    net::steady_timer grace(ioc);
    auto deadline = std::chrono::steady_clock::now();
    std::function<void()> wait_for_sessions = [&] {
      if (hub.sessionCount() == 0 || std::chrono::steady_clock::now() >= deadline) {
        ioc.stop();
        return;
      }
      grace.expires_after(std::chrono::milliseconds(10));
      grace.async_wait([&](boost::system::error_code) { wait_for_sessions(); });
    };
    signals.async_wait([&](boost::system::error_code ec, int signal) {
      if (ec) return;
      std::printf("capstack-server: signal %d, shutting down\n", signal);
      listener->stop();
      hub.closeAll();
      deadline = std::chrono::steady_clock::now() + std::chrono::seconds(2);
      wait_for_sessions();
    });

    std::vector<std::thread> threads;
    for (int i = 1; i < options.io_threads; ++i)
      threads.emplace_back([&] {
        pthread_setname_np(pthread_self(), "capstack-io");
        ioc.run();
      });
    ioc.run();  // the main thread keeps the process's name
    for (auto& t : threads) t.join();
    hub.stopPublisher();
    if (capture) capture->stop();
    if (markers) markers->stop();
    loop.stop();
    std::printf("capstack-server: stopped after %llu ticks, %llu overruns\n",
                static_cast<unsigned long long>(metrics.ticks.load()), static_cast<unsigned long long>(metrics.overruns.load()));
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "capstack-server: %s\n", e.what());
    return 1;
  }
}
