#pragma once
// The control loop: owns the controller and the robot, runs on its own thread at a fixed rate on
// steady_clock, applies queued commands between ticks and publishes a snapshot after each tick.
// Other threads only use submit(), sessionClosed(), the snapshot buffer, takeOutbox() and the
// published documents.

#include "loop/grippers.hpp"
#include "loop/robot.hpp"
#include "robot/measurement_check.hpp"
#include "perception/marker_frame.hpp"
#include "loop/skeleton_driver.hpp"
#include "loop/target_modes.hpp"
#include "net/robot_geometry.hpp"
#include "protocol/command.hpp"
#include "state/metrics.hpp"
#include "state/snapshot.hpp"

#include "capstack/controller/controller.hpp"
#include "capstack/controller/motion_stats.hpp"
#include "capstack/perception/object_tracker.hpp"
#include "capstack/perception/perception_config.hpp"
#include "capstack/scenario/scenario.hpp"

#include <atomic>
#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

namespace capstack::server {

using SharedText = std::shared_ptr<const std::string>;

// A message for one session, or for every session subscribed to events (session 0).
struct Outgoing {
  std::uint64_t session = 0;
  SharedText text;
};

class Recorder;

struct LoopOptions {
  double rate = 500.0;          // Hz
  double stream_rate = 60.0;    // Hz
  double lease_timeout = 0.2;   // s
  std::size_t queue_capacity = 1024;
  // Wake-up: sleep until spin_seconds before the deadline, then spin to it (costs about
  // spin_seconds × rate of one core; 0 = sleep only). realtime_priority > 0 asks for SCHED_FIFO
  // at that priority (needs CAP_SYS_NICE or an rtprio limit; refused → a warning, normal policy).
  double spin_seconds = 0.0;
  int realtime_priority = 0;
  // Under the normal policy: ask the scheduler (EEVDF, Linux ≥ 6.6) for this time slice. A slice
  // shorter than the other threads' lets the waking loop preempt them instead of waiting for
  // theirs to end. 0: the kernel's default.
  double slice_seconds = 0.0;
  // Pin the loop's thread to this CPU (-1: no pinning). The caller keeps its other threads off it.
  int cpu = -1;
  bool token_required = false;
  std::string token;
  Recorder* recorder = nullptr;  // --record: accepted input-stream commands go here
  MeasurementLimits measurement;  // a measuring backend's bounds (robot.tracking_limit, ...)
  GripperSetup grippers;          // the scenario's grippers section (the gripper command)
  // A measuring backend without a valid measurement for longer than this holds the robot
  // (robot fault measurement_stale) [s]: robot.measurement_timeout, --measurement-timeout.
  double measurement_timeout = 0.05;
};

class ControlLoop {
 public:
  using Clock = std::chrono::steady_clock;

  ControlLoop(const scenario::Scenario& scenario, std::unique_ptr<controller::Controller> controller,
              std::unique_ptr<Robot> robot, LoopOptions options, Metrics& metrics);
  ~ControlLoop();
  ControlLoop(const ControlLoop&) = delete;
  ControlLoop& operator=(const ControlLoop&) = delete;

  void start();
  void stop();
  bool running() const { return running_.load(); }
  std::uint64_t ticks() const { return ticks_.load(std::memory_order_relaxed); }

  // Network side. False when the queue is full (the caller answers "busy").
  bool submit(std::uint64_t session, protocol::Message message);
  void sessionClosed(std::uint64_t session);
  // Marker perception (docs/markers.md). setPerception before start(); the config outlives the
  // loop. submitMarkers: from the marker worker; false when the queue is full.
  void setPerception(const perception::PerceptionConfig* config);
  bool submitMarkers(std::shared_ptr<const MarkerFrame> frame);
  // The operator's session (0: none), readable from any thread.
  std::uint64_t operatorSession() const { return operator_shared_.load(std::memory_order_acquire); }

  // Publisher side. wakeups() changes whenever a state frame is due or the outbox has messages.
  SnapshotBuffer& snapshots() { return snapshots_; }
  std::atomic<std::uint64_t>& wakeups() { return wakeups_; }
  std::uint64_t framesDue() const { return frames_due_.load(std::memory_order_acquire); }
  void takeOutbox(std::vector<Outgoing>& into);
  // Wakes a waiting publisher (for shutdown).
  void poke();

  // /api/model, rebuilt by the loop after stack or pair edits.
  SharedText modelDocument() const;
  // The visual/collision meshes /api/model names (constant: readable from any thread).
  const RobotGeometry& geometry() const { return geometry_; }
  // The static part of hello: scenario, robot, counts (the stack as at startup).
  const nlohmann::json& modelSummary() const { return summary_; }
  const std::vector<std::string>& pairNames() const { return pair_names_; }
  const LoopOptions& options() const { return options_; }

 private:
  struct Incoming {
    std::uint64_t session = 0;
    std::optional<protocol::Message> message;  // nullopt (and no markers): the session closed
    std::shared_ptr<const MarkerFrame> markers;
  };
  struct ObjectMeta {
    Clock::time_point updated;
    double ttl = 0.0;
    bool stale = false;
  };
  struct Reply;

  void run();
  void configureThread();
  Clock::duration waitUntil(Clock::time_point deadline);
  void applyCommands(Clock::time_point now);
  void apply(std::uint64_t session, const protocol::Message& m, Clock::time_point now);
  nlohmann::json execute(std::uint64_t session, const protocol::Command& c, Clock::time_point now);
  void checkLease(Clock::time_point now);
  void checkObjects(Clock::time_point now);
  void applyMarkers(const MarkerFrame& frame, Clock::time_point now);
  void checkTracked(Clock::time_point now);
  void applyRole(std::size_t object);
  // Object or operator (marker_objects.cpp): the mode of a task an object names (nullptr: none).
  TaskMode* taskMode(std::string_view task);
  // The target an object gives a task by its mode; false: the task is the operator's (write nothing).
  bool objectTarget(std::size_t object, std::string_view task, const Eigen::Vector3d& current, Eigen::Vector3d& p,
                    Eigen::Vector3d& v, bool live);
  void operatorTargets(const protocol::SetTargets& cmd);  // set_targets applied: the blends' operator parts
  nlohmann::json setTargetMode(const protocol::SetTargetMode& cmd, std::uint64_t session);
  nlohmann::json targetModesJson() const;
  void lapse(const char* reason);
  void renew(Clock::time_point now);
  void holdTargets();
  void measureRobot(Clock::time_point now);
  void robotFault(const char* cause, const nlohmann::json& joint, const nlohmann::json& value);
  void fillSnapshot(Snapshot& s, double jitter);
  void sizeSnapshot(Snapshot& s);
  void rebuildModelDocument();
  void event(nlohmann::json e);
  void send(std::uint64_t session, const nlohmann::json& j);
  nlohmann::json stackJson() const;

  const scenario::Scenario& scenario_;
  std::unique_ptr<controller::Controller> controller_;
  std::unique_ptr<Robot> robot_;
  LoopOptions options_;
  Metrics& metrics_;
  double period_;
  nlohmann::json summary_;
  std::vector<std::string> pair_names_;

  std::thread thread_;
  std::atomic<bool> running_{false}, stop_{false};
  std::atomic<std::uint64_t> ticks_{0};

  std::mutex queue_mutex_;
  std::vector<Incoming> queue_, draining_;

  std::mutex outbox_mutex_;
  std::vector<Outgoing> outbox_;
  std::atomic<std::uint64_t> wakeups_{0}, frames_due_{0};

  mutable std::mutex model_mutex_;
  SharedText model_doc_;
  std::uint64_t model_version_ = 0;
  bool model_dirty_ = true;

  SnapshotBuffer snapshots_;
  std::vector<std::uint8_t> pair_active_;
  Eigen::VectorXd q_measured_, q_commanded_;
  controller::MotionStats command_stats_;  // chatter of the commanded q̇ (capstack_chatter_ticks_total)
  // A measuring backend: the check of each measurement, and the fault that holds the robot until
  // release_estop acknowledges it (docs/protocol.md, "Robot faults").
  MeasurementCheck measurement_check_;
  Eigen::VectorXd tracking_;  // per joint q_measured − the previous tick's command (0 without)
  RobotGeometry geometry_;
  const char* robot_fault_ = nullptr;
  const char* measurement_cause_ = nullptr;  // the last measurement's, nullptr: good
  bool measured_ = false, have_command_ = false;
  Clock::time_point last_valid_measurement_{};
  bool last_usable_ = false;  // the last measurement reached the controller
  std::vector<nlohmann::json> robot_events_;  // the backend's, taken each tick

  // Control-thread state.
  std::uint64_t operator_ = 0;
  Clock::time_point last_keepalive_{};
  bool lapsed_ = false, watchdog_hold_ = false, estop_ = false;
  std::map<std::string, ObjectMeta> object_meta_;
  double time_ = 0.0;
  std::atomic<std::uint64_t> operator_shared_{0};

  // Marker perception, control thread.
  const perception::PerceptionConfig* perception_ = nullptr;
  std::optional<perception::ObjectTracker> tracker_;
  std::vector<CameraSnap> cameras_;
  std::vector<TrackedSnap> tracked_;
  std::vector<perception::ObjectMotion> motion_;  // per object: what the controller is given
  std::vector<std::uint8_t> rejected_;            // per object: no free object slot (reported once)
  std::vector<std::string> became_stale_;
  std::vector<TaskMode> task_modes_;
  double received_ = 0.0;  // arrival [Unix s] of the command being applied
  SkeletonDriver skeleton_;
};

}  // namespace capstack::server
