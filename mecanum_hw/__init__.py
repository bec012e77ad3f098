"""The real robot: Dynamixel Protocol 2.0 codec and the OpenCR client over pyserial."""
