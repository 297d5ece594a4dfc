// reflex-calib command line: `imu`, `dynamics`, `excitation`, `imu-model` and `thresholds` subcommands. In a library so that
// the tests run the exact code path of the executable (exit codes, output files) in-process.
#pragma once

#include <ostream>

namespace reflex::calib {

// Exit status (reflex/service/cli.h): 0 success, 1 calibration failed on the input (message on
// err, no output written), 2 usage error or an unreadable / invalid robot file.
int run_cli(int argc, const char* const* argv, std::ostream& out, std::ostream& err);

}  // namespace reflex::calib
