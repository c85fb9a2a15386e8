#include "loop/control_loop.hpp"

#include "record/recorder.hpp"

#include "capstack/scenario/json_values.hpp"
#include "capstack/scenario/task_factory.hpp"
#include "capstack/tasks/collision_avoidance_task.hpp"
#include "capstack/tasks/frame_task.hpp"
#include "capstack/tasks/gaze_task.hpp"
#include "capstack/tasks/joint_tasks.hpp"
#include "capstack/tasks/multi_point_task.hpp"
#include "loop/run_queue_wait.hpp"
#include "loop/thread_affinity.hpp"
#include "state/unix_time.hpp"

#include <pthread.h>
#include <sched.h>
#include <sys/prctl.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <type_traits>

namespace capstack::server {
namespace {

using nlohmann::json;
namespace pr = protocol;

// A command failure with a protocol error code.
struct CommandError {
  std::string code, message;
};

[[noreturn]] void fail(std::string code, std::string message) { throw CommandError{std::move(code), std::move(message)}; }

double toSeconds(ControlLoop::Clock::duration d) { return std::chrono::duration<double>(d).count(); }

Eigen::Vector3d v3(const pr::Vec3& v) { return {v[0], v[1], v[2]}; }

// struct sched_attr of sched_setattr(2); glibc has no wrapper and <linux/sched/types.h> clashes
// with <sched.h>.
struct SchedAttr {
  std::uint32_t size = sizeof(SchedAttr), sched_policy = 0;
  std::uint64_t sched_flags = 0;
  std::int32_t sched_nice = 0;
  std::uint32_t sched_priority = 0;
  std::uint64_t sched_runtime = 0, sched_deadline = 0, sched_period = 0;
};

bool isFrameKind(const std::string& k) { return k == "position" || k == "orientation" || k == "pose"; }

}  // namespace

ControlLoop::ControlLoop(const scenario::Scenario& scenario, std::unique_ptr<controller::Controller> controller,
                         std::unique_ptr<Robot> robot, LoopOptions options, Metrics& metrics)
    : scenario_(scenario), controller_(std::move(controller)), robot_(std::move(robot)), options_(std::move(options)),
      metrics_(metrics), period_(1.0 / options_.rate), command_stats_(controller_->model().a_max),
      measurement_check_(controller_->model(), options_.measurement),
      tracking_(Eigen::VectorXd::Zero(controller_->model().nq)), geometry_(controller_->model()),
      skeleton_(scenario.skeleton, controller_->model(), controller_->home()) {
  const auto& cm = controller_->collisions();
  for (const auto& p : cm.pairs()) pair_names_.push_back(p.name);
  pair_active_.assign(cm.pairs().size(), 0);
  q_measured_ = controller_->q();
  q_commanded_ = controller_->q();
  queue_.reserve(options_.queue_capacity);
  draining_.reserve(options_.queue_capacity);
  robot_events_.reserve(256);
  summary_ = {{"scenario", scenario_.name},
              {"robot", controller_->model().name},
              {"joints", controller_->model().nq},
              {"capsules", cm.capsules().size()},
              {"pairs", cm.pairCount()},
              {"self_pairs", cm.selfPairCount()},
              {"object_capacity", cm.objects().size()},
              {"backend", robot_->name()}};
  json stack = json::array();
  for (const auto& level : controller_->stack().levels()) {
    json names = json::array();
    for (const auto& t : level) names.push_back(t->name());
    stack.push_back(names);
  }
  summary_["stack"] = stack;
  for (const auto& o : cm.objects())
    if (o.active) object_meta_[o.name] = {Clock::now(), 0.0, false};
  snapshots_.forEach([&](Snapshot& s) { sizeSnapshot(s); });
  rebuildModelDocument();
}

ControlLoop::~ControlLoop() { stop(); }

void ControlLoop::start() {
  stop_ = false;
  last_valid_measurement_ = Clock::now();
  running_ = true;
  thread_ = std::thread([this] {
    configureThread();
    run();
  });
}

void ControlLoop::configureThread() {
  pthread_setname_np(pthread_self(), "capstack-loop");
  if (options_.cpu >= 0) {
    if (const int err = pinCurrentThread(options_.cpu); err != 0)
      std::fprintf(stderr, "warning: the control loop could not be pinned to CPU %d (%s)\n", options_.cpu, std::strerror(err));
  }
  // The default timer slack (50 µs) lets the kernel wake the loop up to 50 µs late on purpose.
  prctl(PR_SET_TIMERSLACK, 1UL, 0UL, 0UL, 0UL);
  if (options_.realtime_priority > 0) {
    sched_param sp{};
    sp.sched_priority = options_.realtime_priority;
    const int err = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
    if (err == 0) {
      std::printf("  control loop: SCHED_FIFO priority %d\n", options_.realtime_priority);
      return;
    }
    std::fprintf(stderr, "warning: SCHED_FIFO priority %d refused (%s); the control loop runs at normal priority\n",
                 options_.realtime_priority, std::strerror(err));
  }
  if (options_.slice_seconds > 0) {
    // Without a short slice, a loop waking while the network threads (or anything else) run
    // waits for their slice (~1–3 ms) to end: that was most of its jitter under load. No
    // privilege is needed; older kernels ignore or refuse it (then: the default slice).
    SchedAttr attr;
    attr.sched_policy = SCHED_OTHER;
    attr.sched_runtime = static_cast<std::uint64_t>(options_.slice_seconds * 1e9);
    if (syscall(SYS_sched_setattr, 0, &attr, 0U) == 0)
      std::printf("  control loop: normal policy, %.0f us time slice\n", options_.slice_seconds * 1e6);
    else
      std::fprintf(stderr, "warning: a %.0f us time slice was refused (%s); the control loop has the kernel's default slice\n",
                   options_.slice_seconds * 1e6, std::strerror(errno));
  }
}

// Returns the longest step of the clock between two reads while spinning: the spin takes no
// lock and makes no system call, so a step much longer than a read means the thread was not
// running — preempted by another thread (then it also waited on a run queue) or, in a VM, its
// virtual CPU not run by the host.
ControlLoop::Clock::duration ControlLoop::waitUntil(Clock::time_point deadline) {
  const auto spin = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(options_.spin_seconds));
  Clock::duration longest{0};
  if (spin.count() > 0) {
    std::this_thread::sleep_until(deadline - spin);
    for (auto last = Clock::now(); last < deadline;) {
#if defined(__x86_64__) || defined(__i386__)
      __builtin_ia32_pause();
#endif
      const auto now = Clock::now();
      longest = std::max(longest, now - last);
      last = now;
    }
  } else {
    std::this_thread::sleep_until(deadline);
  }
  return longest;
}

void ControlLoop::stop() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
  running_ = false;
}

bool ControlLoop::submit(std::uint64_t session, protocol::Message message) {
  std::lock_guard lock(queue_mutex_);
  if (queue_.size() >= options_.queue_capacity) return false;
  queue_.push_back({session, std::move(message), nullptr});
  return true;
}

bool ControlLoop::submitMarkers(std::shared_ptr<const MarkerFrame> frame) {
  std::lock_guard lock(queue_mutex_);
  if (queue_.size() >= options_.queue_capacity) return false;
  Incoming in;
  in.markers = std::move(frame);
  queue_.push_back(std::move(in));
  return true;
}

void ControlLoop::sessionClosed(std::uint64_t session) {
  std::lock_guard lock(queue_mutex_);
  queue_.push_back({session, std::nullopt, nullptr});  // always accepted: losing it would keep a dead operator
}

void ControlLoop::takeOutbox(std::vector<Outgoing>& into) {
  std::lock_guard lock(outbox_mutex_);
  into.swap(outbox_);
}

void ControlLoop::poke() {
  wakeups_.fetch_add(1, std::memory_order_release);
  wakeups_.notify_all();
}

SharedText ControlLoop::modelDocument() const {
  std::lock_guard lock(model_mutex_);
  return model_doc_;
}

void ControlLoop::send(std::uint64_t session, const json& j) {
  auto text = std::make_shared<const std::string>(j.dump(-1, ' ', false, json::error_handler_t::replace));
  std::lock_guard lock(outbox_mutex_);
  outbox_.push_back({session, std::move(text)});
}

void ControlLoop::event(json e) {
  e["type"] = "event";
  e["tick"] = controller_->lastReport().tick;
  e["time"] = time_;
  send(0, e);
}

json ControlLoop::stackJson() const {
  json stack = json::array();
  for (const auto& level : controller_->stack().levels()) {
    json tasks = json::array();
    for (const auto& t : level) tasks.push_back(scenario::describeTask(*t, controller_->model()));
    stack.push_back(tasks);
  }
  return stack;
}

void ControlLoop::rebuildModelDocument() {
  const auto& m = controller_->model();
  const auto& cm = controller_->collisions();
  json joints = json::array();
  for (int i = 0; i < m.nq; ++i) {
    auto lim = [](double v) { return std::isfinite(v) ? json(v) : json(nullptr); };
    // "continuous": a continuous joint has no position limits (lower/upper null), by its URDF type.
    const model::JointType type = m.joints[static_cast<std::size_t>(m.q_joint[static_cast<std::size_t>(i)])].type;
    joints.push_back({{"name", m.q_names[static_cast<std::size_t>(i)]},
                      {"index", i},
                      {"type", type == model::JointType::Prismatic ? "prismatic" : type == model::JointType::Continuous ? "continuous" : "revolute"},
                      {"continuous", type == model::JointType::Continuous},
                      {"lower", lim(m.q_lower[i])},
                      {"upper", lim(m.q_upper[i])},
                      {"velocity", lim(m.v_max[i])},
                      {"acceleration", lim(m.a_max[i])}});
  }
  json links = json::array();
  for (const auto& l : m.links) {
    json link = geometry_.linkFields(links.size());
    link["name"] = l.name;
    if (l.parent_joint >= 0) {
      const auto& j = m.joints[static_cast<std::size_t>(l.parent_joint)];
      link["parent"] = m.links[static_cast<std::size_t>(j.parent_link)].name;
      link["joint"] = j.name;
    } else {
      link["parent"] = nullptr;
    }
    links.push_back(link);
  }
  json capsules = json::array();
  for (const auto& c : cm.capsules())
    capsules.push_back({{"name", c.name},
                        {"link", m.links[static_cast<std::size_t>(c.link)].name},
                        {"a", scenario::toJson(c.a_L)},
                        {"b", scenario::toJson(c.b_L)},
                        {"radius", c.radius}});
  json pairs = json::array();
  for (int p = 0; p < cm.pairCount(); ++p) {
    const auto& pair = cm.pairs()[static_cast<std::size_t>(p)];
    const auto& prm = cm.params(p);
    pairs.push_back({{"index", p},
                     {"name", pair.name},
                     {"a", cm.capsules()[static_cast<std::size_t>(pair.a)].name},
                     {"b", pair.b >= 0 ? json(cm.capsules()[static_cast<std::size_t>(pair.b)].name) : json(nullptr)},
                     {"object_slot", pair.object >= 0 ? json(pair.object) : json(nullptr)},
                     {"d_s", prm.d_s},
                     {"d_i", prm.d_i},
                     {"epsilon", prm.epsilon},
                     {"enabled", prm.enabled}});
  }
  json home = json::array();
  for (int i = 0; i < m.nq; ++i) home.push_back(controller_->home()[i]);
  json doc{{"version", ++model_version_},
           {"scenario", scenario_.name},
           {"robot", m.name},
           {"rate", options_.rate},
           {"stream_rate", options_.stream_rate},
           {"joints", joints},
           {"home", home},
           {"links", links},
           {"capsules", capsules},
           {"pairs", pairs},
           {"object_capacity", cm.objects().size()},
           {"stack", stackJson()},
           {"skeleton", scenario::toJson(skeleton_.setup())},
           {"target_modes", targetModesJson()},
           {"backend", {{"name", robot_->name()}, {"tracking_limit", options_.measurement.tracking}}}};
  auto text = std::make_shared<const std::string>(doc.dump(-1, ' ', false, json::error_handler_t::replace));
  std::lock_guard lock(model_mutex_);
  model_doc_ = std::move(text);
  model_dirty_ = false;
}

// ---------------------------------------------------------------------------------------------
// The loop

void ControlLoop::run() {
  const auto period = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(period_));
  const auto stream_period = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(1.0 / options_.stream_rate));
  auto deadline = Clock::now();
  auto next_frame = deadline;
  auto rate_window = deadline;
  std::uint64_t rate_ticks = 0;
  RunQueueWait run_queue;
  while (!stop_.load(std::memory_order_relaxed)) {
    const auto woke = Clock::now();
    const double jitter = toSeconds(woke - deadline);
    metrics_.jitter_seconds.observe(jitter);

    applyCommands(woke);
    checkLease(woke);
    checkObjects(woke);
    checkTracked(woke);
    measureRobot(woke);
    controller_->setHold(estop_ || watchdog_hold_ || robot_fault_ != nullptr);
    const auto& report = controller_->tick(period_);
    robot_->syncObjects(controller_->collisions());
    robot_->write(controller_->q(), controller_->qdot());
    q_commanded_ = controller_->q();
    have_command_ = true;
    time_ = static_cast<double>(report.tick) * period_;

    metrics_.tick_seconds.observe(report.timing.total);
    metrics_.solve_seconds.observe(report.timing.solve);
    metrics_.ticks.fetch_add(1, std::memory_order_relaxed);
    if (report.held) metrics_.held_ticks.fetch_add(1, std::memory_order_relaxed);
    const std::uint64_t chatter_before = command_stats_.chatterTicks();
    command_stats_.observe(controller_->qdot(), period_);
    if (command_stats_.chatterTicks() != chatter_before) metrics_.chatter_ticks.fetch_add(1, std::memory_order_relaxed);

    Snapshot& s = snapshots_.back();
    fillSnapshot(s, jitter);
    snapshots_.publish();
    ticks_.store(report.tick, std::memory_order_relaxed);
    if (model_dirty_) rebuildModelDocument();

    bool wake = false;
    if (woke >= next_frame) {
      next_frame += stream_period;
      if (next_frame < woke) next_frame = woke + stream_period;
      frames_due_.fetch_add(1, std::memory_order_release);
      wake = true;
    }
    {
      std::lock_guard lock(outbox_mutex_);
      wake = wake || !outbox_.empty();
    }
    if (wake) poke();
    // Read after the tick's work so that the system call does not delay it: the wait counted
    // then also covers the tick itself, which is rarely preempted.
    if (const double waited = run_queue.sinceMark(); waited >= 0.0) metrics_.runqueue_wait_seconds.observe(waited);

    ++rate_ticks;
    if (woke - rate_window >= std::chrono::seconds(1)) {
      metrics_.measured_rate_mhz.store(static_cast<std::uint64_t>(static_cast<double>(rate_ticks) / toSeconds(woke - rate_window) * 1e3),
                                       std::memory_order_relaxed);
      rate_window = woke;
      rate_ticks = 0;
    }

    deadline += period;
    const auto end = Clock::now();
    if (end > deadline) {
      metrics_.overruns.fetch_add(1, std::memory_order_relaxed);
      // Far behind (e.g. the process was stopped): skip the missed ticks instead of racing.
      if (end - deadline > 4 * period) deadline = end;
    }
    run_queue.mark();
    metrics_.spin_gap_seconds.observe(toSeconds(waitUntil(deadline)));
  }
  running_ = false;
}

// A bad measurement (not finite, outside the limits) never reaches the controller; a tracking
// error does, so that the hold starts where the robot is. A measuring backend that delivers no
// valid measurement for longer than the measurement timeout, or reports a fault of its own (a
// driver disconnected, a driver's fault bit), holds the robot too. The first fault holds the
// robot until release_estop acknowledges it, which it can only once the measurement is good again.
void ControlLoop::measureRobot(Clock::time_point now) {
  robot_->takeEvents(robot_events_);
  for (auto& e : robot_events_) event(std::move(e));
  robot_events_.clear();
  measured_ = robot_->read(q_measured_);
  if (!robot_->measures() && !measured_) return;
  const char* check = nullptr;
  if (measured_) {
    check = measurement_check_.check(q_measured_, have_command_ ? &q_commanded_ : nullptr);
    if (have_command_) tracking_ = q_measured_ - q_commanded_;
    const bool usable = check == nullptr || std::strcmp(check, "tracking_error") == 0;
    if (usable) {
      controller_->setMeasuredConfiguration(q_measured_);
      last_valid_measurement_ = now;
    }
    last_usable_ = usable;
  } else if (last_usable_) {
    // No new measurement this tick (a dropped or late packet): the controller works from the
    // last one again instead of integrating its own command ahead of the robot.
    controller_->setMeasuredConfiguration(q_measured_);
  }
  const double age = toSeconds(now - last_valid_measurement_);
  const char* own = robot_->measurementFault();
  if (own != nullptr) measurement_cause_ = own;
  else if (measured_) measurement_cause_ = check;
  else if (age > options_.measurement_timeout) measurement_cause_ = "measurement_stale";
  // else: no new measurement yet, within the timeout: the last one's verdict stands.
  if (measurement_cause_ == nullptr || robot_fault_ != nullptr) return;
  if (measurement_cause_ == check && check != nullptr) {
    const int j = measurement_check_.joint();
    const double v = measurement_check_.value();
    robotFault(check, j >= 0 ? json(controller_->model().q_names[static_cast<std::size_t>(j)]) : json(nullptr),
               std::isfinite(v) ? json(v) : json(nullptr));
  } else if (std::strcmp(measurement_cause_, "measurement_stale") == 0) {
    robotFault(measurement_cause_, nullptr, age);  // value: seconds since the last valid measurement
  } else {
    robotFault(measurement_cause_, nullptr, nullptr);
  }
}

void ControlLoop::robotFault(const char* cause, const json& joint, const json& value) {
  robot_fault_ = cause;
  event({{"event", "robot_fault"}, {"cause", cause}, {"joint", joint}, {"value", value}});
}

void ControlLoop::applyCommands(Clock::time_point now) {
  {
    std::lock_guard lock(queue_mutex_);
    if (queue_.empty()) return;
    draining_.swap(queue_);
  }
  for (Incoming& in : draining_) {
    if (in.markers) {
      applyMarkers(*in.markers, now);
    } else if (in.message) {
      apply(in.session, *in.message, now);
    } else if (in.session == operator_) {
      operator_ = 0;
      event({{"event", "operator"}, {"session", nullptr}, {"state", "released"}});
      if (!watchdog_hold_) lapse("operator_disconnected");
    }
  }
  draining_.clear();
  operator_shared_.store(operator_, std::memory_order_release);
}

void ControlLoop::apply(std::uint64_t session, const protocol::Message& m, Clock::time_point now) {
  received_ = m.received > 0.0 ? m.received : unixNow();
  json reply;
  try {
    if (pr::needsOperator(m.command) && session != operator_)
      fail("not_operator", "'" + m.type + "' needs the operator role (take_operator first)");
    reply = execute(session, m.command, now);
    reply["type"] = "ack";
    metrics_.commands_accepted.fetch_add(1, std::memory_order_relaxed);
    if (options_.recorder && m.raw && pr::isRecorded(m.command)) options_.recorder->record(m.received, m.raw);
  } catch (const CommandError& e) {
    reply = {{"type", "error"}, {"code", e.code}, {"message", e.message}};
  } catch (const std::exception& e) {  // std::invalid_argument / ModelError from the core
    reply = {{"type", "error"}, {"code", "invalid_argument"}, {"message", e.what()}};
  }
  if (reply["type"] == "error") metrics_.commands_rejected.fetch_add(1, std::memory_order_relaxed);
  reply["id"] = m.id;
  reply["command"] = m.type;
  send(session, reply);
}

void ControlLoop::renew(Clock::time_point now) {
  last_keepalive_ = now;
  lapsed_ = false;
  if (watchdog_hold_) {
    watchdog_hold_ = false;
    event({{"event", "watchdog"}, {"state", "recovered"}, {"session", operator_}});
  }
}

void ControlLoop::lapse(const char* reason) {
  lapsed_ = true;
  watchdog_hold_ = true;
  holdTargets();
  event({{"event", "watchdog"}, {"state", "lapsed"}, {"reason", reason}});
}

// Freeze the targets where they are: drop feed-forward velocities (the operator's parts of blends too).
void ControlLoop::holdTargets() {
  for (TaskMode& tm : task_modes_) tm.operator_velocity.setZero();
  for (const auto& level : controller_->stack().levels())
    for (const auto& t : level)
      if (auto* f = dynamic_cast<tasks::FrameTask*>(t.get())) {
        f->setTargetPosition(f->targetPosition());
        f->setTargetOrientation(f->targetOrientation());
      } else if (auto* mp = dynamic_cast<tasks::MultiPointTask*>(t.get())) {
        for (int p = 0; p < static_cast<int>(mp->points().size()); ++p)
          if (mp->hasTarget(p)) mp->setTarget(p, mp->target(p));
      }
}

void ControlLoop::checkLease(Clock::time_point now) {
  if (operator_ == 0 || lapsed_) return;
  if (toSeconds(now - last_keepalive_) > options_.lease_timeout) lapse("lease_timeout");
}

void ControlLoop::checkObjects(Clock::time_point now) {
  for (auto& [name, meta] : object_meta_)
    if (!meta.stale && meta.ttl > 0.0 && toSeconds(now - meta.updated) > meta.ttl) {
      meta.stale = true;
      event({{"event", "object_stale"}, {"object", name}});
    }
}

json ControlLoop::execute(std::uint64_t session, const protocol::Command& command, Clock::time_point now) {
  auto& c = *controller_;
  auto& stack = c.stack();
  return std::visit(
      [&](const auto& cmd) -> json {
        using T = std::decay_t<decltype(cmd)>;
        if constexpr (std::is_same_v<T, pr::Subscribe>) {
          return json::object();  // handled by the session; never queued
        } else if constexpr (std::is_same_v<T, pr::Heartbeat>) {
          renew(now);
          return json::object();
        } else if constexpr (std::is_same_v<T, pr::TakeOperator>) {
          if (options_.token_required && cmd.token != options_.token) fail("bad_token", "wrong or missing operator token");
          if (operator_ != 0 && operator_ != session && !lapsed_)
            fail("operator_taken", "session " + std::to_string(operator_) + " holds the operator role");
          const bool changed = operator_ != session;
          operator_ = session;
          renew(now);
          if (changed) event({{"event", "operator"}, {"session", session}, {"state", "taken"}});
          return {{"role", "operator"}, {"session", session}};
        } else if constexpr (std::is_same_v<T, pr::ReleaseOperator>) {
          if (operator_ != session) return {{"role", "observer"}};
          operator_ = 0;
          event({{"event", "operator"}, {"session", nullptr}, {"state", "released"}});
          if (!watchdog_hold_) lapse("operator_released");
          return {{"role", "observer"}};
        } else if constexpr (std::is_same_v<T, pr::SetTargets>) {
          // Check every entry first, then apply; undo on a failure half-way (all or nothing).
          std::vector<std::pair<tasks::Task*, json>> plan;
          for (const auto& t : cmd.targets) {
            tasks::Task* task = stack.find(t.task);
            if (!task) fail("unknown_task", "no task '" + t.task + "'");
            if (const TaskMode* tm = taskMode(t.task); tm && tm->mode == perception::TargetMode::Object && tm->steered_by >= 0)
              fail("task_owned", "task '" + t.task + "' follows the tracked object '" +
                                     perception_->objects[static_cast<std::size_t>(tm->steered_by)].name +
                                     "' (mode \"object\"): set_target_mode \"operator\" or \"blend\" to steer it");
            const std::string kind = task->kind();
            if (!t.frame.is_null()) {
              if (!isFrameKind(kind)) fail("invalid_field", "targets." + t.task + ": a " + kind + " task takes no frame target");
              plan.emplace_back(task, json{{"target", t.frame}});
            } else if (!t.point.is_null()) {
              if (kind != "gaze") fail("invalid_field", "targets." + t.task + ": 'point' is for gaze tasks, this is " + kind);
              plan.emplace_back(task, json{{"target", t.point}});
            } else {
              if (kind != "multi_point") fail("invalid_field", "targets." + t.task + ": 'points' is for multi_point tasks, this is " + kind);
              plan.emplace_back(task, json{{"targets", t.points}});
            }
          }
          std::vector<std::pair<tasks::Task*, json>> undo;
          try {
            for (auto& [task, params] : plan) {
              const json before = scenario::describeTask(*task, c.model());
              json restore = json::object();
              if (before.contains("target")) restore["target"] = before["target"];
              if (before.contains("points")) {
                json pts = json::object();
                for (const auto& p : before["points"]) pts[p["name"].get<std::string>()] = p["target"];
                restore["targets"] = pts;
              }
              scenario::updateTask(*task, params, c);
              undo.emplace_back(task, restore);
            }
          } catch (...) {
            for (auto it = undo.rbegin(); it != undo.rend(); ++it) scenario::updateTask(*it->first, it->second, c);
            throw;
          }
          operatorTargets(cmd);
          renew(now);
          return {{"tasks", plan.size()}};
        } else if constexpr (std::is_same_v<T, pr::PushTask>) {
          stack.push(scenario::makeTask(cmd.spec, c));
          const std::string name = cmd.spec["name"].template get<std::string>();
          const int level = stack.levelOf(name);
          model_dirty_ = true;
          event({{"event", "task_pushed"}, {"task", name}, {"level", level}, {"session", session}});
          return {{"level", level}, {"stack", stackJson()}};
        } else if constexpr (std::is_same_v<T, pr::PopTask>) {
          if (stack.levelCount() == 0) fail("invalid_argument", "the stack is empty");
          const auto task = stack.pop();
          model_dirty_ = true;
          event({{"event", "task_popped"}, {"task", task->name()}, {"session", session}});
          return {{"task", task->name()}, {"stack", stackJson()}};
        } else if constexpr (std::is_same_v<T, pr::InsertTask>) {
          if (cmd.level > stack.levelCount() || (cmd.share && cmd.level >= stack.levelCount()))
            fail("out_of_range", "level " + std::to_string(cmd.level) + " is beyond the stack (" +
                                     std::to_string(stack.levelCount()) + " levels)");
          stack.insert(scenario::makeTask(cmd.spec, c), cmd.level, cmd.share);
          const std::string name = cmd.spec["name"].template get<std::string>();
          const int level = stack.levelOf(name);
          model_dirty_ = true;
          event({{"event", "task_inserted"}, {"task", name}, {"level", level}, {"session", session}});
          return {{"level", level}, {"stack", stackJson()}};
        } else if constexpr (std::is_same_v<T, pr::RemoveTask>) {
          if (!stack.find(cmd.name)) fail("unknown_task", "no task '" + cmd.name + "'");
          stack.remove(cmd.name);
          model_dirty_ = true;
          event({{"event", "task_removed"}, {"task", cmd.name}, {"session", session}});
          return {{"task", cmd.name}, {"stack", stackJson()}};
        } else if constexpr (std::is_same_v<T, pr::MoveTask>) {
          if (!stack.find(cmd.name)) fail("unknown_task", "no task '" + cmd.name + "'");
          stack.move(cmd.name, cmd.level, cmd.share);
          const int level = stack.levelOf(cmd.name);
          model_dirty_ = true;
          event({{"event", "task_moved"}, {"task", cmd.name}, {"level", level}, {"session", session}});
          return {{"level", level}, {"stack", stackJson()}};
        } else if constexpr (std::is_same_v<T, pr::UpdateTask>) {
          tasks::Task* task = stack.find(cmd.name);
          if (!task) fail("unknown_task", "no task '" + cmd.name + "'");
          // Values equal to the current ones change nothing: no event, no new model version.
          if (scenario::updateTask(*task, cmd.params, c, "params")) {
            model_dirty_ = true;
            event({{"event", "task_updated"}, {"task", cmd.name}, {"session", session}});
          }
          return {{"task", scenario::describeTask(*task, c.model())}};
        } else if constexpr (std::is_same_v<T, pr::UpdatePair>) {
          auto& cm = c.collisions();
          const int pair = cm.findPair(cmd.a, cmd.b);
          if (pair < 0) fail("unknown_pair", "no collision pair (" + cmd.a + ", " + cmd.b + ")");
          scenario::updatePairParams(cm, pair, cmd.params, "pair " + cm.pairs()[static_cast<std::size_t>(pair)].name);
          const auto& p = cm.params(pair);
          model_dirty_ = true;
          json r{{"pair", pair}, {"name", cm.pairs()[static_cast<std::size_t>(pair)].name},
                 {"d_s", p.d_s}, {"d_i", p.d_i}, {"epsilon", p.epsilon}, {"enabled", p.enabled}};
          json e = r;
          e["event"] = "pair_updated";
          e["session"] = session;
          event(e);
          return r;
        } else if constexpr (std::is_same_v<T, pr::SetObject>) {
          auto& cm = c.collisions();
          const int existing = cm.findObject(cmd.name);
          geometry::Shape shape = geometry::Sphere{0.05};
          if (!cmd.shape.is_null()) shape = scenario::parseShape(cmd.shape, "shape");
          else if (existing >= 0) shape = cm.objects()[static_cast<std::size_t>(existing)].shape;
          Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
          X.translation() = v3(cmd.position);
          if (cmd.orientation) {
            const auto& q = *cmd.orientation;
            X.linear() = Eigen::Quaterniond(q[3], q[0], q[1], q[2]).normalized().toRotationMatrix();
          } else if (existing >= 0) {
            X.linear() = cm.objects()[static_cast<std::size_t>(existing)].X_WO.linear();
          }
          const int slot = cm.setObject(cmd.name, shape, X, v3(cmd.velocity));
          if (slot < 0)
            fail("invalid_argument", existing < 0 ? "no free object slot (capacity " + std::to_string(cm.objects().size()) + ")"
                                                  : "invalid object shape");
          auto& meta = object_meta_[cmd.name];
          const bool was_stale = meta.stale;
          meta = {now, cmd.ttl, false};
          if (existing < 0) event({{"event", "object_appeared"}, {"object", cmd.name}, {"session", session}});
          else if (was_stale) event({{"event", "object_appeared"}, {"object", cmd.name}, {"session", session}, {"was_stale", true}});
          return {{"slot", slot}};
        } else if constexpr (std::is_same_v<T, pr::RemoveObject>) {
          if (!c.collisions().removeObject(cmd.name)) fail("unknown_object", "no object '" + cmd.name + "'");
          object_meta_.erase(cmd.name);
          event({{"event", "object_removed"}, {"object", cmd.name}, {"session", session}});
          return json::object();
        } else if constexpr (std::is_same_v<T, pr::SetTargetMode>) {
          if (!perception_) fail("not_supported", "the scenario has no perception: no task is steered by an object");
          if (!taskMode(cmd.task)) {
            std::string names;
            for (const TaskMode& tm : task_modes_) names += (names.empty() ? "" : ", ") + tm.task;
            fail("unknown_task", "no object of the perception map steers task '" + cmd.task + "' (those steered: " +
                                     (names.empty() ? "none" : names) + ")");
          }
          return setTargetMode(cmd, session);
        } else if constexpr (std::is_same_v<T, pr::SkeletonFrame> || std::is_same_v<T, pr::SkeletonCalibrate> ||
                             std::is_same_v<T, pr::SkeletonConfig> || std::is_same_v<T, pr::SkeletonClear>) {
          try {
            if constexpr (std::is_same_v<T, pr::SkeletonFrame>) {
              json r = skeleton_.frame(cmd, received_, unixNow(), c);
              for (json& e : skeleton_.takeEvents()) {
                e["session"] = session;
                event(std::move(e));
              }
              renew(now);
              return r;
            } else if constexpr (std::is_same_v<T, pr::SkeletonCalibrate>) {
              json r = skeleton_.calibrate(cmd.mode, unixNow());
              event({{"event", "skeleton_calibrated"}, {"mode", cmd.mode}, {"session", session}});
              return r;
            } else if constexpr (std::is_same_v<T, pr::SkeletonConfig>) {
              json r = skeleton_.configure(cmd.params, c.model());
              model_dirty_ = true;
              event({{"event", "skeleton_configured"}, {"session", session}});
              return r;
            } else {
              skeleton_.clear(c);
              event({{"event", "skeleton_cleared"}, {"session", session}});
              return json::object();
            }
          } catch (const SkeletonError& e) {
            fail(e.code, e.message);
          }
        } else if constexpr (std::is_same_v<T, pr::EStop>) {
          if (!estop_) event({{"event", "estop"}, {"session", session}});
          estop_ = true;
          return {{"estop", true}};
        } else if constexpr (std::is_same_v<T, pr::ReleaseEStop>) {
          if (robot_fault_ != nullptr) {
            if (measurement_cause_ != nullptr)
              fail("robot_fault", std::string("the robot's measurement is still bad (") + measurement_cause_ + "): the robot stays held");
            event({{"event", "robot_fault_cleared"}, {"cause", robot_fault_}, {"session", session}});
            robot_fault_ = nullptr;
          }
          if (estop_) event({{"event", "estop_released"}, {"session", session}});
          estop_ = false;
          return {{"estop", false}};
        } else if constexpr (std::is_same_v<T, pr::Reset>) {
          if (!robot_->simulated()) fail("simulation_only", "reset moves the robot instantly: simulation only");
          c.setConfiguration(c.home());
          robot_->place(c.q());
          q_commanded_ = c.q();
          for (const auto& level : stack.levels())
            for (const auto& t : level)
              if (auto* f = dynamic_cast<tasks::FrameTask*>(t.get())) f->holdCurrent(c.kinematics());
          event({{"event", "reset"}, {"session", session}});
          return json::object();
        } else if constexpr (std::is_same_v<T, pr::SetJointPositions>) {
          if (!robot_->simulated()) fail("simulation_only", "set_joint_positions is for the simulation only");
          const auto& m = c.model();
          Eigen::VectorXd q = c.q();
          if (cmd.positions.is_array()) {
            if (static_cast<int>(cmd.positions.size()) != m.nq)
              fail("invalid_field", "positions: expected " + std::to_string(m.nq) + " values");
            for (int i = 0; i < m.nq; ++i) q[i] = cmd.positions[static_cast<std::size_t>(i)].template get<double>();
          } else {
            for (const auto& [joint, value] : cmd.positions.items()) {
              const int i = m.qIndex(joint);
              if (i < 0) fail("invalid_field", "positions: unknown joint '" + joint + "'");
              q[i] = value.template get<double>();
            }
          }
          if (!c.setConfiguration(q)) fail("invalid_argument", "positions: rejected by the controller");
          robot_->place(c.q());
          q_commanded_ = c.q();
          for (const auto& level : stack.levels())
            for (const auto& t : level)
              if (auto* f = dynamic_cast<tasks::FrameTask*>(t.get())) f->holdCurrent(c.kinematics());
          event({{"event", "joint_positions_set"}, {"session", session}});
          return json::object();
        } else if constexpr (std::is_same_v<T, pr::Gripper>) {
          // The scenario's gripper joints of this hand go to their posture reference; the event
          // tells every client (and a driver of a gripper outside the model) either way.
          json joints = json::object();
          if (const Gripper* g = findGripper(options_.grippers, cmd.task)) {
            auto* posture = dynamic_cast<tasks::PostureTask*>(stack.find(g->posture));
            if (!posture) fail("unknown_task", "the gripper of '" + cmd.task + "' drives posture task '" + g->posture + "', not in the stack");
            Eigen::VectorXd ref = posture->reference();
            for (const auto& j : g->joints) {
              ref[j.q_index] = g->position(j, cmd.value);
              joints[j.name] = ref[j.q_index];
            }
            posture->setReference(ref);
          } else if (!stack.find(cmd.task)) {
            fail("unknown_task", "no task '" + cmd.task + "' (and no gripper of that name in the scenario)");
          }
          renew(now);
          event({{"event", "gripper"}, {"task", cmd.task}, {"value", cmd.value}, {"joints", joints}, {"session", session}});
          return {{"task", cmd.task}, {"value", cmd.value}, {"joints", joints}};
        }
      },
      command);
}

// ---------------------------------------------------------------------------------------------
// Snapshots

void ControlLoop::sizeSnapshot(Snapshot& s) {
  const auto& c = *controller_;
  const auto& cm = c.collisions();
  s.q = c.tickConfiguration();
  s.qdot = c.qdot();
  s.q_commanded = c.q();
  s.qdot_measured = Eigen::VectorXd::Zero(c.model().nq);
  s.tracking = Eigen::VectorXd::Zero(c.model().nq);
  s.capsules.resize(cm.capsules().size());
  s.links.resize(c.model().links.size());
  s.skeleton.source.reserve(64);
  s.pairs.reserve(cm.pairs().size());
  s.objects.resize(cm.objects().size());
  for (auto& o : s.objects) o.name.reserve(64);
  s.levels.resize(static_cast<std::size_t>(c.stack().levelCount()));
  s.tasks.clear();
  int li = 0;
  for (const auto& level : c.stack().levels()) {
    s.levels[static_cast<std::size_t>(li)].first_task = static_cast<int>(s.tasks.size());
    s.levels[static_cast<std::size_t>(li)].task_count = static_cast<int>(level.size());
    for (const auto& t : level) {
      TaskSnap ts;
      ts.name = t->name();
      ts.level = li;
      const std::string kind = t->kind();
      if (kind == "position") ts.target = TaskSnap::Target::Position;
      else if (kind == "orientation") ts.target = TaskSnap::Target::Orientation;
      else if (kind == "pose") ts.target = TaskSnap::Target::Pose;
      else if (kind == "gaze") ts.target = TaskSnap::Target::Gaze;
      else if (const auto* mp = dynamic_cast<const tasks::MultiPointTask*>(t.get())) {
        ts.target = TaskSnap::Target::MultiPoint;
        for (const auto& p : mp->points()) ts.point_names.push_back(p.name);
        ts.point_targets.resize(mp->points().size());
        ts.point_has_target.resize(mp->points().size());
        ts.point_current.resize(mp->points().size());
      }
      s.tasks.push_back(std::move(ts));
    }
    ++li;
  }
  s.stack_version = c.stack().version();
}

void ControlLoop::fillSnapshot(Snapshot& s, double jitter) {
  const auto& c = *controller_;
  const auto& cm = c.collisions();
  const auto& report = c.lastReport();
  if (s.stack_version != c.stack().version()) sizeSnapshot(s);  // allocates only after a stack edit
  s.tick = report.tick;
  s.time = time_;
  s.stamp = unixNow();
  s.jitter = jitter;
  s.status = report.status;
  s.iterations = report.iterations;
  s.held = report.held;
  s.estop = estop_;
  s.watchdog = watchdog_hold_;
  s.operator_session = operator_;
  s.timing = report.timing;
  // One instant: the configuration the tick's kinematics, capsules and pairs were computed at, and
  // the velocity commanded there (c.q() is already the next tick's configuration).
  s.q = c.tickConfiguration();
  s.qdot = c.qdot();
  s.q_commanded = q_commanded_;
  s.measured = measured_;
  s.robot_fault = robot_fault_;
  s.tracking_error = measurement_check_.trackingError();
  s.tracking = tracking_;
  if (const Eigen::VectorXd* v = robot_->measuredVelocity(); v != nullptr && v->size() == s.qdot_measured.size()) {
    s.qdot_measured = *v;
    s.has_qdot_measured = true;
  }
  for (std::size_t i = 0; i < s.capsules.size(); ++i) {
    auto& v = s.capsules[i];
    const int ci = static_cast<int>(i);
    v.head<3>() = cm.segmentStart(ci);
    v.segment<3>(3) = cm.segmentEnd(ci);
    v[6] = cm.capsules()[i].radius;
  }
  const auto& X_WL = c.kinematics().X_WL;
  for (std::size_t i = 0; i < s.links.size() && i < X_WL.size(); ++i) {
    auto& v = s.links[i];
    v.head<3>() = X_WL[i].translation();
    v.tail<4>() = Eigen::Quaterniond(X_WL[i].linear()).coeffs();  // x y z w
  }

  // Which pairs' constraint rows are in the active set.
  const auto& sol = c.solution();
  for (const auto& tr : c.taskRows()) {
    const auto* col = dynamic_cast<const tasks::CollisionAvoidanceTask*>(tr.task);
    if (!col || tr.rows == 0 || tr.level >= static_cast<int>(sol.levels.size())) continue;
    for (const auto& ar : sol.levels[static_cast<std::size_t>(tr.level)].active) {
      const auto r = static_cast<int>(ar.row) - tr.first_row;
      if (r >= 0 && r < tr.rows && r < col->rowCount()) pair_active_[static_cast<std::size_t>(col->pairOfRow(r))] = 1;
    }
  }
  s.pairs.clear();
  s.culled = static_cast<std::size_t>(cm.tickCounters().culled);  // most culled pairs are never asked for
  for (int p = 0; p < cm.pairCount(); ++p) {
    const auto& r = cm.result(p);
    const auto pi = static_cast<std::size_t>(p);
    if (r.evaluated && !r.culled) s.pairs.push_back({p, r.distance, r.p_WA, r.p_WB, pair_active_[pi] != 0});
    pair_active_[pi] = 0;
  }

  s.object_count = 0;
  for (std::size_t slot = 0; slot < cm.objects().size(); ++slot) {
    const auto& o = cm.objects()[slot];
    if (!o.active || s.object_count >= s.objects.size()) continue;
    ObjectSnap& os = s.objects[s.object_count++];
    os.name = o.name;
    os.slot = static_cast<int>(slot);
    os.shape = static_cast<int>(o.shape.index());
    if (const auto* sp = std::get_if<geometry::Sphere>(&o.shape)) os.dims = {sp->radius, 0, 0};
    else if (const auto* bx = std::get_if<geometry::Box>(&o.shape)) os.dims = bx->size;
    else if (const auto* cp = std::get_if<geometry::Capsule>(&o.shape)) os.dims = {cp->radius, cp->length, 0};
    os.position = o.X_WO.translation();
    os.orientation = Eigen::Quaterniond(o.X_WO.linear());
    os.velocity = o.v_WO;
    const auto it = object_meta_.find(o.name);
    os.stale = it != object_meta_.end() && it->second.stale;
  }
  s.cameras = cameras_;  // equal sizes and reserved strings: element-wise, no allocation
  s.tracked = tracked_;
  for (std::size_t k = 0; k < s.target_modes.size() && k < task_modes_.size(); ++k) {
    s.target_modes[k].mode = perception::targetModeName(task_modes_[k].mode);
    s.target_modes[k].weight = task_modes_[k].weight;
    s.target_modes[k].steered_by = task_modes_[k].steered_by;
  }

  // Fixed-size copy; the source name fits the reserved capacity (at most 64 characters).
  s.skeleton = skeleton_.snap();
  skeleton_.lagReport(c, s.skeleton);

  std::size_t ti = 0;
  for (std::size_t li = 0; li < s.levels.size(); ++li) {
    auto& ls = s.levels[li];
    ls.rows = static_cast<int>(c.problem().levels.size() > li ? c.problem().levels[li].rows() : 0);
    ls.active = li < sol.levels.size() ? static_cast<int>(sol.levels[li].active.size()) : 0;
    ls.residual = li < sol.levels.size() ? sol.levels[li].residual_norm : 0.0;
    for (const auto& t : c.stack().levels()[li]) {
      TaskSnap& ts = s.tasks[ti++];
      ts.error = t->error();
      if (const auto* f = dynamic_cast<const tasks::FrameTask*>(t.get())) {
        ts.position = f->targetPosition();
        ts.orientation = f->targetOrientation();
        ts.current = f->current().translation();
      } else if (const auto* g = dynamic_cast<const tasks::GazeTask*>(t.get())) {
        ts.position = g->target();
      } else if (const auto* mp = dynamic_cast<const tasks::MultiPointTask*>(t.get())) {
        for (std::size_t k = 0; k < ts.point_targets.size(); ++k) {
          ts.point_has_target[k] = mp->hasTarget(static_cast<int>(k)) ? 1 : 0;
          ts.point_targets[k] = mp->target(static_cast<int>(k));
          ts.point_current[k] = mp->position(static_cast<int>(k));
        }
      }
    }
  }
}

}  // namespace capstack::server
