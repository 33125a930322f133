#pragma once
// Included by exactly one file of each fuzz target that reads images: OpenEXR's thread pool on
// every tiny image costs more than the image, and one thread reads it just as exactly.
#include <OpenImageIO/imageio.h>

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  OIIO::attribute("exr_threads", -1);
  OIIO::attribute("threads", 1);
  return 0;
}
