#pragma once
/// @file
/// SimScanner: the simulated range scanner, casting the contract §5 ray model into the World.

#include <cstdint>
#include <vector>

#include "pipeline/sim/world.h"
#include "schemas/pose.h"
#include "schemas/range_image.h"
#include "schemas/scanner_config.h"

namespace insitu {

/// A standard normal sample that is a pure function of (key, counter): the counter-th output of
/// a SplitMix64 stream keyed by `key`, turned into a normal by the ziggurat method (further
/// hashes of the same output on the rare rejections). Same arguments, same value, on any thread.
double counter_normal(std::uint64_t key, std::uint64_t counter);

/// Takes range images of the true World.
///
/// Pixel (row, col) looks along pixel_ray_S(config, row, col) from the scanner origin. With the
/// nearest surface at true distance r along that ray (refined in double precision) and incidence
/// angle theta between the ray and the surface normal:
///  - no surface within max_range_m                   -> RangeImage::kBeyondRange (+inf);
///  - r < min_range_m                                 -> RangeImage::kNoReturn (0) (the near
///    surface still blocks the ray: nothing behind it is seen);
///  - theta > breakdown_angle_rad                     -> kNoReturn;
///  - otherwise r + noise_sigma_m * z, z standard normal, CLAMPED to [min_range_m, max_range_m]:
///    a surface in range always gives a hit, so a return never turns into a false free-space
///    claim (+inf) or a false no-return because of noise; the clamp moves it by at most the noise.
/// z = counter_normal(splitmix64(seed), row * width + col), a pure function of the seed and pixel, so
/// the image depends on the pose and seed only, never on thread count or scheduling.
class SimScanner {
 public:
  /// Precomputes the ray table. `world` must outlive the scanner.
  /// @throws std::invalid_argument if the config is inconsistent (size <= 0, fov outside
  ///         (0, pi), min_range_m < 0, max_range_m <= min_range_m, sigma < 0).
  SimScanner(const ScannerConfig& config, const World& world);

  const ScannerConfig& config() const { return config_; }

  /// Takes one range image from scanner pose X_WS (scanner frame S in the world W), bands of
  /// four rows in parallel (std::execution::par). `out` is resized to width x height (its storage reused).
  void scan(const Pose& X_WS, std::uint64_t seed, RangeImage* out) const;

  /// The same image computed on the calling thread only (for benchmarks and checks).
  void scan_serial(const Pose& X_WS, std::uint64_t seed, RangeImage* out) const;

 private:
  // Pixels of rows [4 band, 4 band + 4), in 4 x 4 tiles.
  void scan_band(const Pose& X_WS, std::uint64_t key, int band, float* range_m) const;
  static void prepare(const ScannerConfig& config, RangeImage* out);

  ScannerConfig config_;
  const World* world_;
  double cos_breakdown_;
  // Pixel ray directions in S, one entry per pixel, row-major (structure of arrays).
  std::vector<double> ray_x_S_, ray_y_S_, ray_z_S_;
  std::vector<int> bands_;  // 0 .. ceil(height / 4) - 1, the parallel loop's index range
};

}  // namespace insitu
