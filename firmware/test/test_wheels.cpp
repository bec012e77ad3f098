// Unit conversions, wheel directions, multi-turn unwrapping and the servo set-up.
#include <gtest/gtest.h>

#include <cmath>

#include "mecanum_core/units.hpp"
#include "mecanum_core/wheels.hpp"
#include "sim_xl430.hpp"

namespace mecanum_fw {
namespace {

TEST(Units, VelocityUnitIs0229Rpm) {
  EXPECT_EQ(units::mrad_s_to_units(6355), 265);  // the XL430's velocity limit
  EXPECT_EQ(units::units_to_mrad_s(265), 6355);
  EXPECT_EQ(units::units_to_mrad_s(1), 24);
  EXPECT_EQ(units::mrad_s_to_units(-1000), -42);  // 1 rad/s / 0.0239808 = 41.7
  EXPECT_EQ(units::mrad_s_to_units(0), 0);
  // Round trip within half a unit for any speed the wheels can do.
  for (int32_t mrad = -7000; mrad <= 7000; mrad += 37) {
    EXPECT_LE(std::abs(units::units_to_mrad_s(units::mrad_s_to_units(mrad)) - mrad), 12);
  }
}

TEST(Units, TicksAre4096PerTurn) {
  EXPECT_EQ(units::ticks_to_mrad(4096), 6283);
  EXPECT_EQ(units::ticks_to_mrad(-4096), -6283);
  EXPECT_EQ(units::ticks_to_mrad(1024), 1571);
  EXPECT_EQ(units::ticks_to_mrad(4096LL * 1000), 6283185);
  EXPECT_EQ(units::ticks_to_mrad(1), 2);
}

TEST(Units, DirectionMaskFlipsOnlyItsWheels) {
  EXPECT_EQ(units::directed(100, 0x0A, 0), 100);
  EXPECT_EQ(units::directed(100, 0x0A, 1), -100);
  EXPECT_EQ(units::directed(100, 0x0A, 2), 100);
  EXPECT_EQ(units::directed(100, 0x0A, 3), -100);
  EXPECT_EQ(units::directed(INT32_MIN, 0x01, 0), -static_cast<int64_t>(INT32_MIN));
}

class WheelsTest : public ::testing::Test {
 protected:
  static constexpr uint8_t kIds[4] = {1, 2, 3, 4};
  sim::SimXl430Bus bus;
  Wheels wheels{bus, kIds};
};

TEST_F(WheelsTest, ConfigureSetsVelocityModeNoDelayAndTheWatchdog) {
  ASSERT_TRUE(wheels.configure());
  for (int i = 0; i < 4; ++i) {
    EXPECT_EQ(bus.reg8(i, xl430::kOperatingMode), 1);
    EXPECT_EQ(bus.reg8(i, xl430::kReturnDelayTime), 0);
    EXPECT_EQ(bus.reg8(i, xl430::kBusWatchdog), 10);
    EXPECT_EQ(bus.reg32(i, xl430::kVelocityLimit), 265);
    EXPECT_EQ(bus.reg8(i, xl430::kTorqueEnable), 0);
  }
  // A second configure finds the EEPROM right and leaves it alone.
  const uint32_t writes = bus.eeprom_writes();
  ASSERT_TRUE(wheels.configure());
  EXPECT_EQ(bus.eeprom_writes(), writes);
}

TEST_F(WheelsTest, ConfigureFailsWhenAServoIsMissing) {
  bus.set_responding(2, false);
  EXPECT_FALSE(wheels.configure());
}

TEST_F(WheelsTest, UnwrapsTheInt32PositionAcrossItsWrapAround) {
  bus.advance_to(0);
  bus.set_position_ticks(0, 2147483647.0 - 10.0);
  ASSERT_TRUE(wheels.read_state());
  const int64_t start = wheels.position_ticks(0);
  bus.set_position_ticks(0, 2147483647.0 + 30.0);  // the register wraps to about -2^31 + 30
  ASSERT_TRUE(wheels.read_state());
  EXPECT_LT(bus.reg32(0, xl430::kPresentPosition), 0);
  EXPECT_EQ(wheels.position_ticks(0) - start, 40);
}

TEST_F(WheelsTest, PositionContinuesAcrossAReboot) {
  bus.advance_to(0);
  bus.set_position_ticks(1, 5 * 4096.0 + 100.0);
  ASSERT_TRUE(wheels.read_state());
  const int64_t before = wheels.position_ticks(1);
  ASSERT_TRUE(wheels.reboot(1));  // the servo restarts its count within one turn
  ASSERT_TRUE(wheels.read_state());
  EXPECT_EQ(bus.reg32(1, xl430::kPresentPosition), 100);
  EXPECT_EQ(wheels.position_ticks(1), before);
}

TEST_F(WheelsTest, SimulatedServoFollowsAFirstOrderResponseUpToItsSpeedLimit) {
  ASSERT_TRUE(wheels.configure());
  ASSERT_TRUE(wheels.set_torque(true));
  bus.advance_to(0);
  const int32_t goal[4] = {100, -100, 265, 0};
  ASSERT_TRUE(wheels.write_goal_units(goal));
  const double unit = 0.229 * 2 * M_PI / 60;
  bus.advance_to(30);  // one time constant: 63 %
  EXPECT_NEAR(bus.velocity_rad_s(0) / (100 * unit), 1 - std::exp(-1.0), 0.05);
  for (uint32_t t = 40; t <= 400; t += 10) {  // keep the bus watchdog fed
    ASSERT_TRUE(wheels.write_goal_units(goal));
    bus.advance_to(t);
  }
  ASSERT_TRUE(wheels.read_state());
  EXPECT_NEAR(wheels.velocity_units(0), 100, 1);
  EXPECT_NEAR(wheels.velocity_units(1), -100, 1);
  // 265 units = 6.355 rad/s, near the no-load speed of 6.36 rad/s: the torque-speed line limits it.
  EXPECT_LT(bus.velocity_rad_s(2), 265 * unit);
  EXPECT_GT(bus.velocity_rad_s(2), 6.0);
  EXPECT_EQ(wheels.velocity_units(3), 0);
  // Encoder integration: 0.4 s near 100 units.
  EXPECT_NEAR(wheels.position_ticks(0), 100 * unit * 0.37 * 4096 / (2 * M_PI), 40);
}

TEST_F(WheelsTest, BusWatchdogStopsAServoWhoseMasterHung) {
  ASSERT_TRUE(wheels.configure());
  ASSERT_TRUE(wheels.set_torque(true));
  bus.advance_to(0);
  const int32_t goal[4] = {200, 200, 200, 200};
  ASSERT_TRUE(wheels.write_goal_units(goal));
  bus.advance_to(150);
  EXPECT_GT(bus.velocity_rad_s(0), 4.0);
  bus.advance_to(600);  // nothing on the bus for 450 ms > 200 ms
  EXPECT_EQ(bus.reg8(0, xl430::kBusWatchdog), 0xFF);
  EXPECT_NEAR(bus.velocity_rad_s(0), 0.0, 0.05);
  EXPECT_FALSE(bus.write(1, xl430::kGoalVelocity, reinterpret_cast<const uint8_t*>(&goal[0]), 4));
  ASSERT_TRUE(wheels.configure());  // clears the fired watchdog
  EXPECT_EQ(bus.reg8(0, xl430::kBusWatchdog), 10);
}

}  // namespace
}  // namespace mecanum_fw

namespace mecanum_fw {
namespace {

TEST(SimXl430, AFedGapDoesNotFireTheWatchdogButStillMovesTheWheel) {
  static constexpr uint8_t kIds[4] = {1, 2, 3, 4};
  sim::SimXl430Bus bus;
  Wheels wheels{bus, kIds};
  ASSERT_TRUE(wheels.configure());
  ASSERT_TRUE(wheels.set_torque(true));
  bus.advance_to(0);
  const int32_t goal[4] = {100, 100, 100, 100};
  ASSERT_TRUE(wheels.write_goal_units(goal));
  bus.advance_to_fed(500);  // the host, not the board, stopped for 500 ms
  EXPECT_EQ(bus.reg8(0, xl430::kBusWatchdog), 10);
  EXPECT_GT(bus.position_ticks(0), 500.0);
  bus.advance_to(800);  // a real silence of 300 ms does fire it
  EXPECT_EQ(bus.reg8(0, xl430::kBusWatchdog), 0xFF);
}

}  // namespace
}  // namespace mecanum_fw
