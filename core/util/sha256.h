#pragma once
// SHA-256 (FIPS 180-4), used to record what every file was computed from.
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>

namespace skin {

class Sha256 {
 public:
  Sha256();
  void update(const void* data, std::size_t size);
  void update(std::string_view text) { update(text.data(), text.size()); }
  std::string hexDigest();  // finalises; the object must not be updated afterwards

 private:
  // `blocks` 64-byte blocks: with the CPU's SHA extensions where it has them (x86-64 SHA-NI,
  // about four times faster: LUTs, search trees and shots are hashed on every fit), else in C++.
  void compress(const unsigned char* data, std::size_t blocks);
  std::uint32_t state_[8];
  unsigned char buffer_[64];
  std::size_t bufferSize_ = 0;
  std::uint64_t totalBytes_ = 0;
};

std::string sha256Hex(std::string_view bytes);
// Throws skin::Error naming the file when it cannot be read.
std::string sha256File(const std::filesystem::path& path);

}  // namespace skin
