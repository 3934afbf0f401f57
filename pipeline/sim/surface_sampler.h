#pragma once
/// @file
/// Samples of the true object surfaces of a scene, uniform by area, each marked observable or
/// not. The ground truth of `insitu evaluate` (contract §3) and of report.json's coverage.
///
/// Observable, precisely. A sample p on an object's surface, with unit outward normal n, is
/// observable if and only if
///   (a) p lies inside the scene's object_bbox (the model is only ever built there), and
///   (b) p + surface_offset_m * n (the start point) is not inside any object or obstacle, and
///       at least one of a fixed set of K escape directions d — the normal itself and K - 1
///       directions spread evenly (a Fibonacci spiral by solid angle) over the cone of half
///       angle breakdown_angle (the scanner's, scene "scanner.breakdown_angle_deg") around n —
///       gives a ray from the start point along d that meets no surface of any object or
///       obstacle within escape_distance_m (World::cast).
///       "Inside shape S": the first surface of S met by the ray from the start point along n
///       is met from S's inside (World Hit::front_face false); exact for closed, consistently
///       wound shapes, so a mesh wound inside out hides what lies outside it.
/// So a scanner placed along such a ray, at least escape_distance_m away, would see p at an
/// incidence within its breakdown angle (the arm's reach is not considered). What this excludes:
/// faces resting on or glued to another surface (the offset start point is inside the other
/// solid, so every ray meets it at once), surfaces inside another object or obstacle (parts that
/// interpenetrate), and pockets and gaps narrower than the rays' room to escape (the bottom of
/// a box standing a millimetre above a floor: at 70 degrees from the downward normal a ray
/// meets the floor after 3 mm). Mesh objects are tried on both sides (a mesh may be open or
/// wound inconsistently); for a closed, outward-wound mesh the inner side never escapes, as
/// for the primitives, which are tried on their outer side only.

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "kernels/parallel.h"
#include "pipeline/sim/world.h"
#include "schemas/scene.h"

namespace insitu {

struct SurfaceSamplingConfig {
  /// Samples per square metre of true surface (2e5: about 2.2 mm apart), observable or not.
  double samples_per_m2 = 2e5;
  /// At most this many samples: above it the density is lowered (large objects).
  std::size_t max_samples = 2'000'000;
  /// Seed of the sampling (std::mt19937_64); the samples depend on it and the scene only.
  std::uint64_t seed = 1;
  /// (b) above: how far an escape ray must be free. A scanner head needs room; 0.1 m also
  /// exceeds the contract's default min_range_m (0.05 m), inside which nothing is seen.
  double escape_distance_m = 0.1;
  /// K in (b) above (>= 1; 1 tries the normal only).
  int escape_directions = 64;
  /// The rays start this far off the surface, along the normal: surfaces closer than this
  /// count as touching (glued).
  double surface_offset_m = 1e-4;

  /// Returns false and names the offending key in *error if a value is out of range.
  bool is_valid(std::string* error) const;
};

/// The samples, structure of arrays: every column/entry i describes sample i. World frame W.
struct SurfaceSamples {
  Eigen::Matrix3Xd p_W;                ///< 3 x n, points on the true surfaces, metres
  Eigen::Matrix3Xd normal_W;           ///< 3 x n, unit outward normals (a mesh's winding)
  std::vector<int> object_index;       ///< n, index in Scene::objects
  std::vector<std::uint8_t> observable;  ///< n, 1 if observable (see the file comment)
  double area_m2 = 0.0;                ///< true area of all the objects' surfaces
  std::size_t num_observable = 0;      ///< count of observable[i] == 1

  std::size_t size() const { return observable.size(); }
  /// The observable part of the area, estimated as area_m2 * num_observable / size().
  double observable_area_m2() const {
    return size() == 0 ? 0.0 : area_m2 * static_cast<double>(num_observable) / static_cast<double>(size());
  }
};

/// The K escape directions of (b), in a frame whose +z is the normal: unit vectors with z >=
/// cos(breakdown_angle_rad), the first exactly +z. Precondition: count >= 1, angle in [0, pi/2].
std::vector<Eigen::Vector3d> escape_directions(double breakdown_angle_rad, int count);

/// Samples the surfaces of scene.objects uniformly by area (round(area * samples_per_m2)
/// samples, capped by max_samples; a primitive's faces, caps and sides, a mesh's triangles,
/// each picked with probability proportional to its area) and decides (a) and (b) for each
/// with `world` (which must be World(scene)). Boxes, spheres and cylinders are sampled
/// exactly; meshes by the triangles the scene read (Shape::mesh, posed by X_WO). Deterministic
/// for a given scene and config at any thread count (the rays run in parallel, one result each).
/// @throws std::logic_error for a mesh shape whose triangles were never read.
/// @throws std::invalid_argument naming the key if `config` is not valid.
SurfaceSamples sample_object_surfaces(const Scene& scene, const World& world,
                                      const SurfaceSamplingConfig& config = {},
                                      Parallelism parallelism = {});

/// Total true surface area (m^2) of scene.objects (meshes: Shape::mesh).
double object_surface_area_m2(const Scene& scene);

}  // namespace insitu
