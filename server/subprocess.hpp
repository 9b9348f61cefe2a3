// Running a command (sbatch, squeue, scancel) and reading what it printed, with a time limit.
// No shell: the arguments go to the program as they are.
#pragma once

#include <string>
#include <vector>

namespace colony::server {

struct CommandResult {
  int exit_code = -1;  // -1: could not be started, or killed at the time limit
  std::string out, err;
  bool timed_out = false;
};

// argv[0] is looked up on PATH. Output beyond 16 MiB per stream is dropped.
CommandResult run_command(const std::vector<std::string>& argv, double timeout_seconds = 30);

}  // namespace colony::server
