#include "sim_xl430.hpp"

#include <cmath>
#include <cstring>

#include "mecanum_core/protocol.hpp"

namespace mecanum_fw {
namespace sim {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kRadPerSecPerUnit = 0.229 * 2.0 * kPi / 60.0;
constexpr double kTicksPerRad = 4096.0 / (2.0 * kPi);
constexpr uint16_t kEepromEnd = 64;
constexpr uint16_t kHardwareErrorStatus = 70;
constexpr uint16_t kPresentFirst = 122;  // Moving .. Present Temperature: read-only RAM

bool overlaps(uint16_t addr, uint16_t size, uint16_t field, uint16_t field_size) {
  return addr < field + field_size && field < addr + size;
}

}  // namespace

SimXl430Bus::SimXl430Bus(const ServoParams& params) : params_(params) {
  for (int i = 0; i < kServos; ++i) {
    uint8_t* m = mem_[i];
    dxl::put_u16(m + 0, 1060);  // XL430-W250 model number
    m[6] = 46;                  // firmware version
    m[7] = static_cast<uint8_t>(i + 1);
    m[8] = 3;    // 1 Mbps
    m[9] = 250;  // return delay 500 us (factory default)
    m[11] = 3;   // position mode (factory default)
    dxl::put_u32(m + xl430::kVelocityLimit, 265);
    publish(i);
  }
}

int SimXl430Bus::index_of(uint8_t id) const {
  for (int i = 0; i < kServos; ++i) {
    if (mem_[i][7] == id && responding_[i]) return i;
  }
  return -1;
}

int32_t SimXl430Bus::reg32(int index, uint16_t addr) const {
  return static_cast<int32_t>(dxl::get_u32(mem_[index] + addr));
}

bool SimXl430Bus::accept_write(int i, uint16_t addr, const uint8_t* data, uint16_t size) {
  uint8_t* m = mem_[i];
  if (size == 0 || addr + size > kRegisters) return false;
  const bool torque = m[xl430::kTorqueEnable] != 0;
  if (addr < kEepromEnd && torque) return false;  // Access Error: EEPROM locked with torque on
  if (overlaps(addr, size, kHardwareErrorStatus, 1) || addr + size > kPresentFirst) return false;
  if (overlaps(addr, size, xl430::kGoalVelocity, 4)) {
    if (addr != xl430::kGoalVelocity || size < 4) return false;
    if (m[xl430::kBusWatchdog] == 0xFF) return false;  // watchdog fired: goals blocked
    const int32_t goal = static_cast<int32_t>(dxl::get_u32(data));
    const int32_t limit = static_cast<int32_t>(dxl::get_u32(m + xl430::kVelocityLimit));
    if (goal > limit || goal < -limit) return false;  // Data Limit Error
  }
  if (overlaps(addr, size, xl430::kTorqueEnable, 1)) {
    if (data[xl430::kTorqueEnable - addr] != 0 && m[kHardwareErrorStatus] != 0) return false;
  }
  if (addr < kEepromEnd) ++eeprom_writes_;
  std::memcpy(m + addr, data, size);
  return true;
}

bool SimXl430Bus::write(uint8_t id, uint16_t addr, const uint8_t* data, uint16_t size) {
  const int i = index_of(id);
  if (i < 0) return false;
  heard(i);
  return accept_write(i, addr, data, size);
}

bool SimXl430Bus::read(uint8_t id, uint16_t addr, uint8_t* data, uint16_t size) {
  const int i = index_of(id);
  if (i < 0 || addr + size > kRegisters) return false;
  heard(i);
  std::memcpy(data, mem_[i] + addr, size);
  return true;
}

bool SimXl430Bus::sync_write(uint16_t addr, uint16_t size, const uint8_t* ids, uint8_t count,
                             const uint8_t* data) {
  ++sync_writes_;
  for (uint8_t k = 0; k < count; ++k) {
    const int i = index_of(ids[k]);
    if (i < 0) continue;
    heard(i);
    accept_write(i, addr, data + k * size, size);
  }
  return true;  // a sync write has no status: the master cannot tell
}

uint8_t SimXl430Bus::sync_read(uint16_t addr, uint16_t size, const uint8_t* ids, uint8_t count,
                               uint8_t* data, uint8_t* error) {
  ++sync_reads_;
  // The servos answer in the order listed; the master stops listening at the first one that
  // stays silent (Dynamixel2Arduino's Master::syncRead), so nothing after it counts.
  uint8_t answered = 0;
  for (uint8_t k = 0; k < count; ++k) {
    const int i = index_of(ids[k]);
    if (i < 0 || addr + size > kRegisters) break;
    heard(i);
    std::memcpy(data + k * size, mem_[i] + addr, size);
    // The status error byte: the alert bit while the servo has a hardware error.
    error[k] = mem_[i][kHardwareErrorStatus] != 0 ? xl430::kStatusAlert : 0;
    ++answered;
  }
  return answered;
}

bool SimXl430Bus::reboot(uint8_t id) {
  const int i = index_of(id);
  if (i < 0) return false;
  uint8_t* m = mem_[i];
  m[xl430::kTorqueEnable] = 0;
  m[kHardwareErrorStatus] = 0;
  m[xl430::kBusWatchdog] = 0;
  std::memset(m + xl430::kGoalVelocity, 0, 4);
  // The multi-turn count restarts within one turn, as on the real servo.
  ticks_[i] = std::fmod(ticks_[i], 4096.0);
  if (ticks_[i] < 0) ticks_[i] += 4096.0;
  heard(i);
  publish(i);
  return true;
}

void SimXl430Bus::inject_hardware_error(int index, uint8_t bits) {
  mem_[index][kHardwareErrorStatus] = bits;
  if (bits != 0) mem_[index][xl430::kTorqueEnable] = 0;  // the servo drops torque itself
}

void SimXl430Bus::set_responding(int index, bool responding) { responding_[index] = responding; }

void SimXl430Bus::power_cycle(int index) {
  // RAM comes back at its defaults: torque off, watchdog off, goal 0; EEPROM items stay. The
  // multi-turn count restarts within one turn, as after a reboot.
  uint8_t* m = mem_[index];
  m[xl430::kTorqueEnable] = 0;
  m[kHardwareErrorStatus] = 0;
  m[xl430::kBusWatchdog] = 0;
  std::memset(m + xl430::kGoalVelocity, 0, 4);
  ticks_[index] = std::fmod(ticks_[index], 4096.0);
  if (ticks_[index] < 0) ticks_[index] += 4096.0;
  publish(index);
}

void SimXl430Bus::advance_to(uint32_t now_ms) {
  if (!clock_set_) {
    clock_set_ = true;
    now_ms_ = now_ms;
    for (uint32_t& t : last_packet_ms_) t = now_ms;
    return;
  }
  while (static_cast<int32_t>(now_ms - now_ms_) > 0) {
    ++now_ms_;
    for (int i = 0; i < kServos; ++i) step(i, 0.001, true);
  }
  for (int i = 0; i < kServos; ++i) publish(i);
}

void SimXl430Bus::advance_to_fed(uint32_t now_ms) {
  if (!clock_set_) {
    advance_to(now_ms);
    return;
  }
  while (static_cast<int32_t>(now_ms - now_ms_) > 0) {
    ++now_ms_;
    for (int i = 0; i < kServos; ++i) step(i, 0.001, false);
  }
  for (int i = 0; i < kServos; ++i) {
    if (responding_[i]) last_packet_ms_[i] = now_ms_;
    publish(i);
  }
}

void SimXl430Bus::step(int i, double dt, bool watchdog_on) {
  uint8_t* m = mem_[i];
  const uint8_t watchdog = m[xl430::kBusWatchdog];
  const bool torque = m[xl430::kTorqueEnable] != 0 && m[kHardwareErrorStatus] == 0;
  if (watchdog_on && torque && watchdog != 0 && watchdog != 0xFF &&
      now_ms_ - last_packet_ms_[i] > static_cast<uint32_t>(watchdog) * 20u) {
    m[xl430::kBusWatchdog] = 0xFF;  // fired: stop and refuse goals until cleared
    std::memset(m + xl430::kGoalVelocity, 0, 4);
  }
  double& w = velocity_rad_s_[i];
  const double ts = params_.stall_torque_nm;
  const double wmax = params_.no_load_speed_rad_s;
  const double resisting =
      (w > 0 ? params_.friction_nm : (w < 0 ? -params_.friction_nm : 0.0)) + external_torque_nm_[i];
  double torque_nm = 0.0;
  if (torque && m[xl430::kOperatingMode] == xl430::kVelocityMode) {
    double target = static_cast<int32_t>(dxl::get_u32(m + xl430::kGoalVelocity)) * kRadPerSecPerUnit;
    if (target > wmax) target = wmax;
    if (target < -wmax) target = -wmax;
    torque_nm = params_.inertia_kg_m2 * (target - w) / params_.tau_s + resisting;
    // The torque-speed line of a DC motor: stall torque at rest, none at the no-load speed.
    const double upper = ts * (1.0 - w / wmax);
    const double lower = -ts * (1.0 + w / wmax);
    if (torque_nm > upper) torque_nm = upper;
    if (torque_nm < lower) torque_nm = lower;
    w += (torque_nm - resisting) / params_.inertia_kg_m2 * dt;
  } else {
    // Coasting: friction brings the wheel to rest without reversing it.
    const double dw = params_.friction_nm / params_.inertia_kg_m2 * dt;
    w = std::fabs(w) <= dw ? 0.0 : w - (w > 0 ? dw : -dw);
  }
  load_[i] = torque_nm / ts * 1000.0;
  ticks_[i] += w * dt * kTicksPerRad;
}

void SimXl430Bus::publish(int i) {
  uint8_t* m = mem_[i];
  dxl::put_u16(m + xl430::kPresentLoad,
               static_cast<uint16_t>(static_cast<int16_t>(std::lround(load_[i]))));
  dxl::put_u32(m + xl430::kPresentVelocity,
               static_cast<uint32_t>(static_cast<int32_t>(std::lround(velocity_rad_s_[i] / kRadPerSecPerUnit))));
  const int64_t ticks = static_cast<int64_t>(std::floor(ticks_[i]));
  dxl::put_u32(m + xl430::kPresentPosition, static_cast<uint32_t>(static_cast<uint64_t>(ticks)));
}

}  // namespace sim
}  // namespace mecanum_fw
