#include "pipeline/sim/sim_scanner.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <numeric>
#include <stdexcept>

#include "kernels/parallel.h"

namespace insitu {
namespace {

constexpr std::uint64_t kGolden = 0x9E3779B97F4A7C15ull;

std::uint64_t splitmix64(std::uint64_t x) {
  x += kGolden;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

double uniform01(std::uint64_t h) { return static_cast<double>(h >> 11) * 0x1.0p-53; }  // [0, 1)

/// The tables of Marsaglia and Tsang's ziggurat for the half-normal density f(x) = exp(-x^2/2)
/// with 128 layers of equal area kV: x[i] is layer i's right edge (x[0] the base layer's
/// pseudo-width, x[1] = kR where the tail starts, x[128] = 0), fx[i] = f(x[i]).
struct Ziggurat {
  static constexpr int kLayers = 128;
  static constexpr double kR = 3.442619855899;
  static constexpr double kV = 9.91256303526217e-3;
  std::array<double, kLayers + 1> x{};
  std::array<double, kLayers + 1> fx{};
  Ziggurat() {
    const auto f = [](double v) { return std::exp(-0.5 * v * v); };
    x[0] = kV / f(kR);
    x[1] = kR;
    for (int i = 1; i < kLayers - 1; ++i) x[i + 1] = std::sqrt(-2.0 * std::log(kV / x[i] + f(x[i])));
    x[kLayers] = 0.0;
    for (int i = 0; i <= kLayers; ++i) fx[i] = f(x[i]);
  }
};

constexpr int kTile = 4;    // pixels are cast in kTile x kTile tiles (one 16-ray packet each)
constexpr int kChunk = 64;  // rays handed to the World at once: four tiles

}  // namespace

double counter_normal(std::uint64_t key, std::uint64_t counter) {
  static const Ziggurat z;  // built once, thread-safe
  // Attempt k uses hash h_k: bits 0-6 pick the layer, bit 7 the sign, bits 11-63 the position.
  std::uint64_t h = splitmix64(key + counter * kGolden);
  while (true) {
    const int layer = static_cast<int>(h & 127u);
    const double sign = (h & 128u) ? -1.0 : 1.0;
    const double x = uniform01(h) * z.x[layer];
    if (x < z.x[layer + 1]) return sign * x;  // inside the layer's inner rectangle: ~99% of draws
    h = splitmix64(h);
    if (layer == 0) {  // the tail beyond kR (Marsaglia 1964)
      while (true) {
        const double a = -std::log(1.0 - uniform01(h)) / Ziggurat::kR;
        h = splitmix64(h);
        const double b = -std::log(1.0 - uniform01(h));
        h = splitmix64(h);
        if (2.0 * b > a * a) return sign * (Ziggurat::kR + a);
      }
    }
    // The wedge between the inner rectangle and the curve.
    const double y = z.fx[layer] + uniform01(h) * (z.fx[layer + 1] - z.fx[layer]);
    if (y < std::exp(-0.5 * x * x)) return sign * x;
    h = splitmix64(h);
  }
}

SimScanner::SimScanner(const ScannerConfig& config, const World& world)
    : config_(config), world_(&world), cos_breakdown_(std::cos(config.breakdown_angle_rad)) {
  if (config.width <= 0 || config.height <= 0) throw std::invalid_argument("SimScanner: width and height must be > 0");
  if (!(config.fov_rad > 0.0 && config.fov_rad < kPi)) throw std::invalid_argument("SimScanner: fov must be in (0, pi)");
  if (!(config.min_range_m >= 0.0) || !(config.max_range_m > config.min_range_m)) {
    throw std::invalid_argument("SimScanner: need 0 <= min_range_m < max_range_m");
  }
  if (!(config.noise_sigma_m >= 0.0)) throw std::invalid_argument("SimScanner: noise_sigma_m must be >= 0");
  const std::size_t n = static_cast<std::size_t>(config.width) * config.height;
  ray_x_S_.resize(n);
  ray_y_S_.resize(n);
  ray_z_S_.resize(n);
  for (int row = 0; row < config.height; ++row) {
    for (int col = 0; col < config.width; ++col) {
      const Eigen::Vector3d d = pixel_ray_S(config, row, col);
      const std::size_t i = static_cast<std::size_t>(row) * config.width + col;
      ray_x_S_[i] = d.x();
      ray_y_S_[i] = d.y();
      ray_z_S_[i] = d.z();
    }
  }
  bands_.resize(static_cast<std::size_t>((config.height + kTile - 1) / kTile));
  std::iota(bands_.begin(), bands_.end(), 0);
}

void SimScanner::prepare(const ScannerConfig& config, RangeImage* out) {
  out->width = config.width;
  out->height = config.height;
  out->range_m.resize(static_cast<std::size_t>(config.width) * config.height);
}

void SimScanner::scan_band(const Pose& X_WS, std::uint64_t key, int band, float* range_m) const {
  const Eigen::Matrix3d R_WS = X_WS.linear();
  const Eigen::Vector3d o_W = X_WS.translation();
  const double min_range = config_.min_range_m, max_range = config_.max_range_m;
  const double sigma = config_.noise_sigma_m;
  const int width = config_.width;
  const int row0 = band * kTile, rows = std::min(kTile, config_.height - row0);
  std::array<std::size_t, kChunk> pixel;
  std::array<Eigen::Vector3d, kChunk> d_W;
  std::array<Hit, kChunk> hits;
  // The band's pixels in kTile x kTile tiles, kChunk at a time: a tile is one ray packet.
  int col = 0, n = 0;
  while (col < width || n > 0) {
    while (col < width && n + kTile * kTile <= kChunk) {
      const int cols = std::min(kTile, width - col);
      for (int r = 0; r < rows; ++r) {
        for (int c = 0; c < cols; ++c) {
          const std::size_t i = static_cast<std::size_t>(row0 + r) * width + col + c;
          pixel[n] = i;
          d_W[n] = R_WS * Eigen::Vector3d(ray_x_S_[i], ray_y_S_[i], ray_z_S_[i]);
          ++n;
        }
      }
      col += cols;
    }
    world_->cast_fan(o_W, static_cast<std::size_t>(n), d_W.data(), max_range, hits.data());
    for (int j = 0; j < n; ++j) {
      const std::size_t i = pixel[j];
      const Hit& h = hits[j];
      float value;
      if (!h.hit()) {
        value = RangeImage::kBeyondRange;
      } else if (h.distance_m < min_range || -h.normal_W.dot(d_W[j]) < cos_breakdown_) {
        value = RangeImage::kNoReturn;
      } else {
        double r = h.distance_m;
        if (sigma > 0.0) r = std::clamp(r + sigma * counter_normal(key, i), min_range, max_range);
        value = static_cast<float>(r);
        // A range rounded to float just below min_range must still read as a hit.
        if (!(value > 0.0f)) value = std::nextafter(0.0f, 1.0f);
      }
      range_m[i] = value;
    }
    n = 0;
  }
}

void SimScanner::scan(const Pose& X_WS, std::uint64_t seed, RangeImage* out) const {
  prepare(config_, out);
  const std::uint64_t key = splitmix64(seed);
  float* range_m = out->range_m.data();
  // Bands write disjoint pixels: no two tasks touch the same element of range_m.
  parallel_tasks(bands_.size(), [&](std::size_t i) { scan_band(X_WS, key, bands_[i], range_m); });
}

void SimScanner::scan_serial(const Pose& X_WS, std::uint64_t seed, RangeImage* out) const {
  prepare(config_, out);
  const std::uint64_t key = splitmix64(seed);
  for (int band : bands_) scan_band(X_WS, key, band, out->range_m.data());
}

}  // namespace insitu
