#pragma once
// Large buffers on transparent huge pages. A 2048² fit fills about 700 MB of fresh memory
// (decoded shots, queries, maps); on 4 KiB pages each first touch is a page fault, and on a
// virtual machine those faults cost more than the fit's arithmetic. Debian's kernels give huge
// pages to regions that ask for them (transparent_hugepage=madvise), so big vectors ask before
// they are first written. Elsewhere (another kernel policy or system) this changes nothing.
#include <cstddef>
#include <vector>

namespace skin {

// Smallest buffer worth asking for: a few huge pages (2 MiB each on x86-64).
inline constexpr std::size_t kHugePageBufferBytes = std::size_t{8} << 20;

// Advises the kernel to back [data, data + bytes) with huge pages where it can. Harmless on
// memory already touched, and a no-op for small buffers or where the advice is not supported.
void adviseHugePages(void* data, std::size_t bytes);

// v.reserve(n) / v.resize(n) / v.assign(n, value), with a large new buffer on huge pages before
// it is written.
template <class T, class A>
void reserveLarge(std::vector<T, A>& v, std::size_t n) {
  if (n > v.capacity() && n * sizeof(T) >= kHugePageBufferBytes) {
    std::vector<T, A> fresh;
    fresh.reserve(n);
    adviseHugePages(fresh.data(), n * sizeof(T));
    fresh.assign(v.begin(), v.end());
    v.swap(fresh);
  }
  v.reserve(n);
}
template <class T, class A>
void resizeLarge(std::vector<T, A>& v, std::size_t n) {
  reserveLarge(v, n);
  v.resize(n);
}
template <class T, class A>
void assignLarge(std::vector<T, A>& v, std::size_t n, const T& value) {
  if (n > v.capacity() && n * sizeof(T) >= kHugePageBufferBytes) {
    std::vector<T, A>().swap(v);
    v.reserve(n);
    adviseHugePages(v.data(), n * sizeof(T));
  }
  v.assign(n, value);
}
// A new vector of n value-initialised elements.
template <class T>
std::vector<T> largeVector(std::size_t n) {
  std::vector<T> v;
  resizeLarge(v, n);
  return v;
}

}  // namespace skin
