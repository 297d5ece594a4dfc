// reflex-calib: offline IMU mounting calibration, dynamics identification and detection
// thresholds from recorded LCM logs. See reflex/calib/cli.h.
#include <iostream>

#include "reflex/calib/cli.h"

int main(int argc, char** argv) { return reflex::calib::run_cli(argc, argv, std::cout, std::cerr); }
