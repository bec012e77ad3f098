// Stand-in for the OpenCR package's IMU library (cIMU), the parts the sketch uses.
#pragma once
#include <stdint.h>

struct cIMU_SEN {
  int16_t gyroADC[3];
  int16_t accADC[3];
};
class cIMU {
 public:
  uint8_t begin() { return 0; }
  uint16_t update() { return 0; }
  cIMU_SEN SEN;
  float quat[4];
};
