// The four wheel servos (XL430-W250-T, velocity mode) on the servo bus: set-up, one sync write of
// Goal Velocity and one sync read of load/velocity/position per cycle, multi-turn unwrapping.
#pragma once

#include <stdint.h>

#include "servo_bus.hpp"

namespace mecanum_fw {

constexpr int kWheelCount = 4;  // FL, FR, RL, RR

class Wheels {
 public:
  Wheels(ServoBus& bus, const uint8_t (&ids)[kWheelCount]);

  // Torque off, then the EEPROM items (Return Delay 0, Operating Mode 1 = velocity, Velocity
  // Limit 265; each written only if it differs, to spare the EEPROM) and the Bus Watchdog
  // (cleared, then 10 x 20 ms). True if every servo accepted every item; stops at the first
  // failure.
  bool configure();
  // One SYNC WRITE of Torque Enable to all four servos.
  bool set_torque(bool on);
  // One SYNC WRITE of Goal Velocity (servo frame, 0.229 rpm units).
  bool write_goal_units(const int32_t (&units)[kWheelCount]);
  // One SYNC READ of 126..135; updates the samples of the servos that answered. True if all did.
  bool read_state();
  // One SYNC READ of Hardware Error Status (addr 70). True if all answered.
  bool read_hardware_errors();
  // REBOOT one servo (clears its hardware error); its position is re-based on the next read.
  bool reboot(int wheel);

  uint8_t id(int wheel) const { return ids_[wheel]; }
  // Servo frame values of the last successful read.
  int32_t velocity_units(int wheel) const { return velocity_units_[wheel]; }
  int16_t load(int wheel) const { return load_[wheel]; }
  // Continuous position: the sum of the int32 register's wrap-safe differences, ticks.
  int64_t position_ticks(int wheel) const { return position_ticks_[wheel]; }
  uint8_t hardware_error(int wheel) const { return hw_error_[wheel]; }
  void clear_hardware_error(int wheel) { hw_error_[wheel] = 0; }

 private:
  bool write_if_different(uint8_t id, uint16_t addr, const uint8_t* value, uint16_t size);

  ServoBus& bus_;
  uint8_t ids_[kWheelCount];
  int32_t velocity_units_[kWheelCount] = {};
  int16_t load_[kWheelCount] = {};
  int64_t position_ticks_[kWheelCount] = {};
  int32_t last_raw_position_[kWheelCount] = {};
  bool have_position_[kWheelCount] = {};  // last_raw_position_ is valid
  bool based_[kWheelCount] = {};          // position_ticks_ has been started
  uint8_t hw_error_[kWheelCount] = {};
};

}  // namespace mecanum_fw
