// The `driver` backend's pieces below the network: the capstack.driver.v1 codec (docs/driver.md),
// the newest-wins slot between the io and control threads, and DriverLink/DriverRobot (claim,
// doorbell, faults by connection state and by the driver's status bits).
#include "robot/driver_protocol.hpp"
#include "robot/driver_robot.hpp"
#include "robot/latest_slot.hpp"

#include "demo_controller.hpp"

#include <gtest/gtest.h>

#include <poll.h>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <thread>

using namespace capstack;
using namespace capstack::server;

namespace {

std::string_view view(const std::vector<std::uint8_t>& b) { return {reinterpret_cast<const char*>(b.data()), b.size()}; }

}  // namespace

TEST(DriverProtocol, HelloRoundTripAndTheDocumentedBytes) {
  driver::Hello h{"tok", 500.0, {"j1", "j2"}};
  std::vector<std::uint8_t> out;
  driver::encodeHello(out, h);
  // docs/driver.md, "Hello": the example's bytes.
  const std::uint8_t expected[] = {0x43, 0x53, 0x44, 0x52, 0x01, 0x00, 0x01, 0x00, 0x2b, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
                                   0x00, 0x03, 0x00, 0x00, 0x00, 't',  'o',  'k',  0x00, 0x00, 0x00, 0x00, 0x00, 0x40, 0x7f,
                                   0x40, 0x02, 0x00, 0x00, 0x00, 0x02, 0x00, 'j',  '1',  0x02, 0x00, 'j',  '2'};
  ASSERT_EQ(out.size(), sizeof expected);
  EXPECT_EQ(std::memcmp(out.data(), expected, sizeof expected), 0);
  driver::Header hdr;
  ASSERT_EQ(driver::parseHeader(view(out), hdr), nullptr);
  EXPECT_EQ(hdr.type, driver::Type::Hello);
  driver::Hello back;
  ASSERT_EQ(driver::parseHello(view(out), back), nullptr);
  EXPECT_EQ(back.token, "tok");
  EXPECT_EQ(back.rate, 500.0);
  EXPECT_EQ(back.joints, h.joints);
  // Truncated and padded hellos are refused with their reason.
  auto cut = out;
  cut.pop_back();
  const auto cut_length = static_cast<std::uint32_t>(cut.size());
  std::memcpy(cut.data() + 8, &cut_length, 4);
  EXPECT_STREQ(driver::parseHello(view(cut), back), "truncated");
  auto padded = out;
  padded.push_back(0);
  EXPECT_STREQ(driver::parseHello(view(padded), back), "trailing_bytes");
  h.rate = std::nan("");
  driver::encodeHello(out, h);
  EXPECT_STREQ(driver::parseHello(view(out), back), "bad_rate");
}

TEST(DriverProtocol, HeaderErrors) {
  std::vector<std::uint8_t> f;
  driver::encodeNotice(f, driver::Type::Reject, "wrong_size", "fourteen bytes");
  EXPECT_EQ(f.size(), 46u);  // docs/driver.md, "Reject"
  driver::Header h;
  EXPECT_EQ(driver::parseHeader(view(f), h), nullptr);
  EXPECT_STREQ(driver::parseHeader(view(f).substr(0, 10), h), "short_frame");
  auto bad = f;
  bad[0] = 'X';
  EXPECT_STREQ(driver::parseHeader(view(bad), h), "bad_magic");
  bad = f;
  bad[4] = 2;
  EXPECT_STREQ(driver::parseHeader(view(bad), h), "unsupported_version");
  bad = f;
  bad.push_back(0);
  EXPECT_STREQ(driver::parseHeader(view(bad), h), "length_mismatch");
  bad = f;
  bad[12] = 1;
  EXPECT_STREQ(driver::parseHeader(view(bad), h), "reserved_not_zero");
}

TEST(DriverProtocol, MeasurementAndCommandLayouts) {
  const std::vector<double> q{0.1, 0.0}, qdot{0.0, -0.2}, effort{1.5, -2.5};
  std::vector<std::uint8_t> m;
  driver::encodeMeasurement(m, 7, 12.5, 42, driver::kStatusFault, q, &qdot, nullptr);
  EXPECT_EQ(m.size(), 80u);
  EXPECT_EQ(m.size(), driver::measurementBytes(2, driver::kHasVelocity));
  driver::MeasurementView v;
  ASSERT_EQ(driver::parseMeasurement(view(m), 2, v), nullptr);
  EXPECT_EQ(v.sequence, 7u);
  EXPECT_EQ(v.stamp, 12.5);
  EXPECT_EQ(v.command_sequence, 42u);
  EXPECT_EQ(v.status, driver::kStatusFault);
  EXPECT_EQ(driver::MeasurementView::value(v.q, 0), 0.1);
  EXPECT_EQ(driver::MeasurementView::value(v.qdot, 1), -0.2);
  EXPECT_EQ(v.effort, nullptr);
  EXPECT_STREQ(driver::parseMeasurement(view(m), 3, v), "wrong_size");
  driver::encodeMeasurement(m, 1, 0, 0, 0, q, &qdot, &effort);
  ASSERT_EQ(driver::parseMeasurement(view(m), 2, v), nullptr);
  EXPECT_EQ(driver::MeasurementView::value(v.effort, 1), -2.5);
  m[16 + 28] = 8;  // an unknown field bit
  EXPECT_STREQ(driver::parseMeasurement(view(m), 2, v), "unknown_fields");

  // The command in the driver's order: its joint 0 is the model's joint 2, and so on.
  const double q_model[3] = {1.0, 2.0, 3.0}, qdot_model[3] = {-1.0, -2.0, -3.0};
  const std::vector<int> order{2, 0, 1};
  std::vector<std::uint8_t> c(driver::commandBytes(3));
  const auto* before = c.data();
  driver::encodeCommand(c, 9, 1.25, q_model, qdot_model, order);
  EXPECT_EQ(c.data(), before) << "encoded in place";
  EXPECT_EQ(c.size(), 32u + 48u);
  driver::Header h;
  ASSERT_EQ(driver::parseHeader(view(c), h), nullptr);
  EXPECT_EQ(h.type, driver::Type::Command);
  double got[6];
  std::memcpy(got, c.data() + 32, sizeof got);
  EXPECT_EQ(got[0], 3.0);
  EXPECT_EQ(got[1], 1.0);
  EXPECT_EQ(got[2], 2.0);
  EXPECT_EQ(got[3], -3.0);
  EXPECT_EQ(got[5], -2.0);
}

TEST(LatestSlot, NewestWinsAcrossThreads) {
  LatestSlot<std::uint64_t> slot(0);
  EXPECT_FALSE(slot.take());
  slot.back() = 1;
  slot.publish();
  slot.back() = 2;
  slot.publish();
  ASSERT_TRUE(slot.take());
  EXPECT_EQ(slot.front(), 2u) << "the newest, not the oldest";
  EXPECT_FALSE(slot.take());
  // A producer and a consumer: values only ever increase and the last one arrives.
  constexpr std::uint64_t kCount = 200000;
  std::thread producer([&] {
    for (std::uint64_t i = 3; i <= kCount; ++i) {
      slot.back() = i;
      slot.publish();
    }
  });
  std::uint64_t last = 2, takes = 0;
  while (last < kCount) {
    if (!slot.take()) continue;
    ASSERT_GT(slot.front(), last);
    last = slot.front();
    ++takes;
  }
  producer.join();
  EXPECT_EQ(last, kCount);
  EXPECT_GT(takes, 0u);
}

TEST(DriverLink, ClaimDoorbellAndFaults) {
  auto c = scenario::buildController(test::demoScenario());
  const auto& m = c->model();
  auto link = std::make_shared<DriverLink>(m, DriverConfig{"t", 0.05}, 500.0);
  DriverRobot robot(link);
  EXPECT_TRUE(robot.measures());
  EXPECT_FALSE(robot.simulated());
  EXPECT_STREQ(robot.measurementFault(), "driver_not_connected");
  Eigen::VectorXd q = c->q();
  EXPECT_FALSE(robot.read(q));
  std::uint64_t holder = 0;
  ASSERT_TRUE(link->claim(11, holder));
  EXPECT_FALSE(link->claim(12, holder));
  EXPECT_EQ(holder, 11u);
  EXPECT_EQ(robot.measurementFault(), nullptr);
  // The command reaches the slot and rings the doorbell.
  robot.write(c->q(), Eigen::VectorXd::Constant(m.nq, 0.5));
  pollfd p{link->doorbell(), POLLIN, 0};
  EXPECT_EQ(::poll(&p, 1, 100), 1);
  ASSERT_TRUE(link->commands().take());
  EXPECT_EQ(link->commands().front().sequence, 1u);
  EXPECT_EQ(link->commands().front().qdot[3], 0.5);
  // A measurement from the io side.
  auto& meas = link->measurements().back();
  meas.q = c->q();
  meas.q[2] += 0.01;
  meas.has_qdot = true;
  meas.qdot.setConstant(0.25);
  meas.status = driver::kStatusEStop;
  link->measurements().publish();
  ASSERT_TRUE(robot.read(q));
  EXPECT_EQ(q[2], c->q()[2] + 0.01);
  ASSERT_NE(robot.measuredVelocity(), nullptr);
  EXPECT_EQ((*robot.measuredVelocity())[0], 0.25);
  EXPECT_STREQ(robot.measurementFault(), "driver_estop");
  EXPECT_FALSE(robot.read(q)) << "no new measurement";
  link->measurements().back().status = 0;
  link->measurements().back().finite = false;
  link->measurements().publish();
  robot.read(q);
  EXPECT_STREQ(robot.measurementFault(), "measurement_not_finite");
  // A non-finite measurement followed by a good one before the tick: the slot keeps only the
  // good one, the fault is not lost.
  link->measurements().back().finite = true;
  link->measurements().publish();
  robot.read(q);
  EXPECT_EQ(robot.measurementFault(), nullptr);
  link->measurements().back().finite = false;
  link->measurements().publish();
  link->markNotFinite();
  link->measurements().back().finite = true;
  link->measurements().publish();
  ASSERT_TRUE(robot.read(q));
  EXPECT_STREQ(robot.measurementFault(), "measurement_not_finite");
  link->release(12);  // not the holder: nothing changes
  EXPECT_EQ(link->holder(), 11u);
  link->release(11);
  EXPECT_STREQ(robot.measurementFault(), "driver_disconnected");
  EXPECT_TRUE(link->claim(12, holder)) << "free again";
  // Events queued by the io side reach the control thread.
  link->post({{"event", "driver_connected"}});
  std::vector<nlohmann::json> events;
  robot.takeEvents(events);
  ASSERT_EQ(events.size(), 1u);
  EXPECT_EQ(events[0]["event"], "driver_connected");
}
