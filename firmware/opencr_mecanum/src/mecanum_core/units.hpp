// XL430 unit conversions, in integer arithmetic (exact and the same on the board and the host).
#pragma once

#include <stdint.h>

namespace mecanum_fw {
namespace units {

// One XL430 velocity unit is 0.229 rpm = 0.229 * 2 pi / 60 rad/s = 23.980824 mrad/s.
constexpr int64_t kMicroMradPerSecPerUnit = 23980824;  // 1e-6 mrad/s per unit
// One encoder tick is 2 pi / 4096 rad = 1.533980788 mrad.
constexpr int64_t kNanoMradPerTick = 1533980788;  // 1e-9 mrad per tick
constexpr int32_t kTicksPerRev = 4096;
// The XL430-W250's default Velocity Limit (addr 44): 265 units = 6.355 rad/s.
constexpr int32_t kVelocityLimitUnits = 265;

// Signed integer division rounding half away from zero (d > 0).
constexpr int64_t div_round(int64_t n, int64_t d) {
  return n >= 0 ? (n + d / 2) / d : -((-n + d / 2) / d);
}

// mrad/s -> servo velocity units (0.229 rpm), rounded.
constexpr int32_t mrad_s_to_units(int32_t mrad_s) {
  return static_cast<int32_t>(div_round(static_cast<int64_t>(mrad_s) * 1000000, kMicroMradPerSecPerUnit));
}

// Servo velocity units -> mrad/s, rounded.
constexpr int32_t units_to_mrad_s(int32_t units) {
  return static_cast<int32_t>(div_round(static_cast<int64_t>(units) * kMicroMradPerSecPerUnit, 1000000));
}

// 2 pi * 1e12: nano-mrad per revolution, divided by 1000 (pico -> nano) below.
constexpr int64_t kNanoMradPerRevDiv1000 = kNanoMradPerTick * kTicksPerRev / 1000;

// Encoder ticks (any count, multi-turn) -> mrad, rounded; wraps modulo 2^32 like the register.
// Split into whole turns and the rest to keep the products inside int64 for any realistic count.
// One return statement: the board builds C++11 (gnu++11), where that is all a constexpr may hold.
constexpr int32_t ticks_to_mrad(int64_t ticks) {
  return static_cast<int32_t>(static_cast<uint32_t>(static_cast<uint64_t>(
      div_round((ticks / kTicksPerRev) * kNanoMradPerRevDiv1000 +
                    div_round((ticks % kTicksPerRev) * kNanoMradPerTick, 1000),
                1000000))));
}

// Applies a wheel's mounting direction: servo frame <-> wheel frame (the map is its own inverse).
constexpr int64_t directed(int64_t value, uint8_t direction_mask, int wheel) {
  return ((direction_mask >> wheel) & 1u) ? -value : value;
}

}  // namespace units
}  // namespace mecanum_fw
