// Stand-in for what the Arduino IDE and the OpenCR board package declare, for the sketch glue
// check only (test_firmware_sketch_glue.py). Signatures follow the OpenCR package; the real
// ones may differ in details this check cannot see.
#pragma once
#include <stddef.h>
#include <stdint.h>

#define OUTPUT 1
#define HIGH 1
#define BDPIN_DXL_PWR_EN 31

struct StubSerial {
  void begin(uint32_t) {}
  int available() { return 0; }
  int read() { return -1; }
  size_t write(const uint8_t*, size_t n) { return n; }
};
extern StubSerial Serial;
extern StubSerial Serial3;

void pinMode(int, int);
void digitalWrite(int, int);
void delay(uint32_t);
uint32_t millis();
float getPowerInVoltage();
