// skinstudio: the desktop application when started without a command, the CLI otherwise.
#include <signal.h>

#include "app/cli/command.h"

int main(int argc, char** argv) {
  // A file-size limit (ulimit -f) makes a write fail like a full disk, reported and cleaned up,
  // instead of killing the process mid-capture.
  ::signal(SIGXFSZ, SIG_IGN);
  return skin::cli::dispatch(argc, argv);
}
