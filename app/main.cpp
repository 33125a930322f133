// skinstudio: the desktop application when started without a command, the CLI otherwise.
#include "app/cli/command.h"

int main(int argc, char** argv) {
  return skin::cli::dispatch(argc, argv);
}
