// The throughput limits of this core for the plugin's contact kernel (issue 14, item 2):
// analysis/kernel_bound.py compiles this with the plugin's flags and reads one line per limit.
//
//   sqrt    ns per double of y = sqrt(x)            (vectorised; 2 x 16 kB arrays)
//   div     ns per double of y = a / b              (vectorised; 3 x 16 kB arrays)
//   gather  ns per double of y[e] = x[3 idx[e] + k] (random idx over NATOMS atoms, 3 doubles each)
//   stream  ns per byte of a = b + s c              (arrays of 3 x 32 MB: memory, not cache)
//   l2      ns per byte of a = b + s c              (3 x 256 kB: the L2 cache on cores with
//                                                    >= 1 MB of it, as here; else L3)
//
// Each is the best of REPEAT timings of a loop run long enough to take ~0.1 s.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <vector>

namespace {
using clock_type = std::chrono::steady_clock;
volatile double sink = 0.0;    // keeps every result alive

template <class F> double best_ns(F &&body, long items, int repeat = 5)
{
  double best = 1e300;
  for (int r = 0; r < repeat; r++) {
    const auto t0 = clock_type::now();
    body();
    const double ns = std::chrono::duration<double, std::nano>(clock_type::now() - t0).count();
    best = std::min(best, ns / static_cast<double>(items));
  }
  return best;
}

__attribute__((noinline)) void vsqrt(const double *__restrict x, double *__restrict y, int n)
{
  for (int i = 0; i < n; i++) y[i] = std::sqrt(x[i]);
}
__attribute__((noinline)) void vdiv(const double *__restrict a, const double *__restrict b,
                                    double *__restrict y, int n)
{
  for (int i = 0; i < n; i++) y[i] = a[i] / b[i];
}
__attribute__((noinline)) void vgather(const double *__restrict x, const int *__restrict idx,
                                       double *__restrict y, int n)
{
  for (int e = 0; e < n; e++) {
    const int i = idx[e];
    y[3 * e] = x[3 * i];
    y[3 * e + 1] = x[3 * i + 1];
    y[3 * e + 2] = x[3 * i + 2];
  }
}
__attribute__((noinline)) void triad(double *__restrict a, const double *__restrict b,
                                     const double *__restrict c, double s, long n)
{
  for (long i = 0; i < n; i++) a[i] = b[i] + s * c[i];
}
}    // namespace

int main(int argc, char **argv)
{
  const int natoms = argc > 1 ? std::atoi(argv[1]) : 7000;
  const int nl1 = 2048;    // arrays of 16 kB
  std::vector<double> a(nl1, 2.5), b(nl1, 1.7), y(nl1);
  const int loops = 20000;
  const double t_sqrt = best_ns([&] {
    for (int k = 0; k < loops; k++) { vsqrt(a.data(), y.data(), nl1); sink = sink + y[k % nl1]; }
  }, static_cast<long>(loops) * nl1);
  const double t_div = best_ns([&] {
    for (int k = 0; k < loops; k++) { vdiv(a.data(), b.data(), y.data(), nl1); sink = sink + y[k % nl1]; }
  }, static_cast<long>(loops) * nl1);

  std::mt19937 rng(11);
  const int ne = 4 * natoms;
  std::vector<int> idx(ne);
  for (auto &i : idx) i = static_cast<int>(rng() % natoms);
  std::vector<double> x(3 * natoms, 1.0), yg(3 * ne);
  const int gl = 300;
  const double t_gather = best_ns([&] {
    for (int k = 0; k < gl; k++) { vgather(x.data(), idx.data(), yg.data(), ne); sink = sink + yg[k]; }
  }, static_cast<long>(gl) * 3 * ne);

  auto bandwidth = [&](long n, int reps) {
    std::vector<double> p(n, 1.0), q(n, 2.0), r(n, 3.0);
    return best_ns([&] {
      for (int k = 0; k < reps; k++) { triad(p.data(), q.data(), r.data(), 0.5, n); sink = sink + p[k]; }
    }, static_cast<long>(reps) * n * 3 * 8);
  };
  const double t_stream = bandwidth(4L << 20, 4);
  const double t_l2 = bandwidth(32L << 10, 300);

  std::printf("sqrt %.6g\ndiv %.6g\ngather %.6g\nstream %.6g\nl2 %.6g\n", t_sqrt, t_div,
              t_gather, t_stream, t_l2);
  return sink == 12345.0;
}
