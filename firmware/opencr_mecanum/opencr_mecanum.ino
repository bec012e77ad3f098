// OpenCR 1.0 firmware for a four-wheel Mecanum robot: a Dynamixel Protocol 2.0 device (ID 200)
// on the USB port, driving four XL430-W250-T wheel servos (IDs 1-4 = FL FR RL RR, 1 Mbps,
// velocity mode) on the board's TTL Dynamixel port. See ../README.md (control table, flashing,
// servo set-up, wiring).
//
// This file is thin glue only: everything that can be tested lives in src/mecanum_core (portable
// C++11, built and tested on the host). CI builds the whole sketch as the Arduino IDE does
// (firmware/tools/arduino_build.py) against the real board package and library.
//
// Needs: Arduino IDE, board package "OpenCR" (ROBOTIS; CI builds its sources of 2023-08-01),
// library "Dynamixel2Arduino" (ROBOTIS, 0.8.0).
#include <Dynamixel2Arduino.h>
#include <IMU.h>

#include "src/mecanum_core/board.hpp"

namespace {

constexpr uint32_t kServoBaud = 1000000;
constexpr uint32_t kServoTimeoutMs = 3;          // per servo transaction
constexpr uint32_t kSyncReadTimeoutMs = 3;       // four answers take < 1 ms at 1 Mbps
constexpr uint32_t kBatteryPeriodMs = 100;       // battery ADC at 10 Hz
constexpr float kGyroFactor = 0.0010642f;        // rad/s per LSB (+-2000 deg/s), as TurtleBot3
constexpr float kAccelFactor = 0.000598550415f;  // m/s^2 per LSB (+-2 g), as TurtleBot3

#define DXL_SERIAL Serial3
constexpr int kDxlDirPin = 84;  // OpenCR's TTL/RS-485 direction pin

Dynamixel2Arduino dxl(DXL_SERIAL, kDxlDirPin);
cIMU imu;

// mecanum_fw::ServoBus over Dynamixel2Arduino. Sync read/write descriptors are rebuilt per call
// (the core uses two address ranges); the packet buffer is static, no heap.
class DxlBus : public mecanum_fw::ServoBus {
 public:
  bool write(uint8_t id, uint16_t addr, const uint8_t* data, uint16_t size) override {
    return dxl.write(id, addr, data, size, kServoTimeoutMs);
  }
  bool read(uint8_t id, uint16_t addr, uint8_t* data, uint16_t size) override {
    return dxl.read(id, addr, size, data, size, kServoTimeoutMs) == static_cast<int32_t>(size);
  }
  bool sync_write(uint16_t addr, uint16_t size, const uint8_t* ids, uint8_t count,
                  const uint8_t* data) override {
    if (count > kMaxServos) return false;
    DYNAMIXEL::InfoSyncWriteInst_t info;
    info.packet.p_buf = packet_;
    info.packet.buf_capacity = sizeof(packet_);
    info.packet.is_completed = false;
    info.addr = addr;
    info.addr_length = size;
    info.p_xels = write_xels_;
    info.xel_count = count;
    for (uint8_t i = 0; i < count; ++i) {
      write_xels_[i].id = ids[i];
      write_xels_[i].p_data = const_cast<uint8_t*>(data + i * size);
    }
    info.is_info_changed = true;
    return dxl.syncWrite(&info);  // no status comes back: the core reads torque back itself
  }
  uint8_t sync_read(uint16_t addr, uint16_t size, const uint8_t* ids, uint8_t count,
                    uint8_t* data, uint8_t* error) override {
    if (count > kMaxServos) return 0;
    DYNAMIXEL::InfoSyncReadInst_t info;
    info.packet.p_buf = packet_;
    info.packet.buf_capacity = sizeof(packet_);
    info.packet.is_completed = false;
    info.addr = addr;
    info.addr_length = size;
    info.p_xels = read_xels_;
    info.xel_count = count;
    for (uint8_t i = 0; i < count; ++i) {
      read_xels_[i].id = ids[i];
      read_xels_[i].p_recv_buf = data + i * size;
    }
    info.is_info_changed = true;
    // Master::syncRead listens in the order of ids and stops at the first servo that does not
    // answer: the first `received` blocks are fresh, each with its status error byte.
    uint8_t received = dxl.syncRead(&info, kSyncReadTimeoutMs);
    if (received > count) received = count;
    for (uint8_t i = 0; i < received; ++i) error[i] = read_xels_[i].error;
    return received;
  }
  bool reboot(uint8_t id) override { return dxl.reboot(id, 50); }

 private:
  static constexpr uint8_t kMaxServos = 4;
  uint8_t packet_[128];  // instruction packets only (answers go straight into the core's blocks)
  DYNAMIXEL::XELInfoSyncWrite_t write_xels_[kMaxServos];
  DYNAMIXEL::XELInfoSyncRead_t read_xels_[kMaxServos];
};

class UsbSink : public mecanum_fw::ByteSink {
 public:
  void write(const uint8_t* data, size_t size) override { Serial.write(data, size); }
};

DxlBus bus;
UsbSink usb;
mecanum_fw::Board board(bus, usb);
mecanum_fw::Sensors sensors;
uint32_t last_battery_ms = 0;

// Start-up runs in loop(), one step per pass, so the board answers the USB port between the
// slow steps: Dynamixel2Arduino::begin waits 500 ms for the servos' supply, the IMU's detection
// about 0.1-0.3 s, and the gyro calibration (up to 5 s in cIMU::begin) runs in the background
// while board_status reports "starting".
enum class Boot : uint8_t { kServoPort, kImu, kCalibrating, kRunning };
Boot boot = Boot::kServoPort;
uint32_t boot_started_ms = 0;
constexpr uint32_t kPowerSettleMs = 100;      // after switching the Dynamixel ports' power on
constexpr uint32_t kCalibrationMaxMs = 5000;  // as cIMU::begin
constexpr uint32_t kImuPeriodUs = 5000;       // 200 Hz, as cIMU::begin's default

uint16_t battery_mv() {
  const float v = getPowerInVoltage();  // OpenCR board package: the 12 V input, volts
  return v <= 0.0f ? 0 : static_cast<uint16_t>(v * 1000.0f + 0.5f);
}

// cIMU::begin without its blocking calibration loop: detect and set up the sensor, then let
// update() calibrate (cIMU's update() runs the gyro calibration while it counts down).
void imu_start() {
  imu.aRes = 8.0f / 32768.0f;     // as cIMU::begin: +-8 g
  imu.gRes = 2000.0f / 32768.0f;  // +-2000 deg/s
  imu.mRes = 10.0f * 4912.0f / 32760.0f;
  imu.bConnected = imu.SEN.begin();
}

void step_boot(uint32_t now) {
  switch (boot) {
    case Boot::kServoPort:
      if (now - boot_started_ms < kPowerSettleMs) return;
      dxl.begin(kServoBaud);  // blocks 500 ms (the library's wait for the servos' supply)
      dxl.setPortProtocolVersion(2.0);
      sensors.servo_bus_ready = true;
      boot = Boot::kImu;
      return;
    case Boot::kImu:
      imu_start();
      sensors.imu_ok = imu.bConnected;  // cIMU::begin's return value is always IMU_OK
      boot_started_ms = now;
      boot = sensors.imu_ok ? Boot::kCalibrating : Boot::kRunning;
      sensors.imu_calibrating = sensors.imu_ok;
      return;
    case Boot::kCalibrating:
      if (imu.SEN.gyro_cali_get_done() || now - boot_started_ms > kCalibrationMaxMs) {
        sensors.imu_calibrating = false;
        boot = Boot::kRunning;
      }
      return;
    case Boot::kRunning:
      return;
  }
}

}  // namespace

void setup() {
  Serial.begin(1000000);  // USB CDC: the rate is nominal
  pinMode(BDPIN_DXL_PWR_EN, OUTPUT);
  digitalWrite(BDPIN_DXL_PWR_EN, HIGH);  // power the Dynamixel ports
  sensors.servo_bus_ready = false;
  sensors.imu_ok = true;  // not known yet; "starting" says so
  sensors.imu_calibrating = true;
  sensors.battery_mv = battery_mv();
  boot_started_ms = millis();
  board.begin(boot_started_ms);  // answers at once; no servo traffic until the port is open
}

void loop() {
  const uint32_t now = millis();
  uint8_t rx[64];
  size_t n = 0;
  while (n < sizeof(rx) && Serial.available() > 0) rx[n++] = static_cast<uint8_t>(Serial.read());
  if (n > 0) board.receive(rx, n, now);

  step_boot(now);
  static uint32_t last_imu_us = 0;
  if (imu.bConnected && boot != Boot::kServoPort && micros() - last_imu_us >= kImuPeriodUs) {
    last_imu_us = micros();
    imu.update();
    for (int i = 0; i < 3; ++i) {
      sensors.gyro_rad_s[i] = imu.SEN.gyroADC[i] * kGyroFactor;
      sensors.accel_m_s2[i] = imu.SEN.accADC[i] * kAccelFactor;
    }
    for (int i = 0; i < 4; ++i) sensors.orientation_wxyz[i] = imu.quat[i];
  }
  if (now - last_battery_ms >= kBatteryPeriodMs) {
    last_battery_ms = now;
    sensors.battery_mv = battery_mv();
  }
  board.update(now, sensors);  // safety every pass; the servo cycle every 10 ms
}
