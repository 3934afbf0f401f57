#include "stages/view_planner.h"

#include <algorithm>
#include <cstdio>
#include <stdexcept>
#include <utility>

#include "kernels/ur_kinematics.h"
#include "kernels/view_configs.h"
#include "schemas/error.h"

#include "stages/random_planner.h"
#include "stages/torabi_planner.h"
#include "stages/volumetric_planners.h"

namespace insitu {
namespace {

template <class Planner>
std::unique_ptr<ViewPlanner> make_volumetric(const ViewPlannerSetup& setup) {
  return std::make_unique<Planner>(setup, VolumetricConfig{});
}

struct Registered {
  const char* name;
  std::unique_ptr<ViewPlanner> (*make)(const ViewPlannerSetup&);
};

// The registry: a new planner is one line here.
constexpr Registered kPlanners[] = {
    {"torabi", make_torabi_planner},
    {"random", make_random_planner},
    {"occlusion-aware", make_volumetric<OcclusionAwarePlanner>},
    {"unobserved-voxel", make_volumetric<UnobservedVoxelPlanner>},
    {"rear-side-voxel", make_volumetric<RearSideVoxelPlanner>},
    {"rear-side-entropy", make_volumetric<RearSideEntropyPlanner>},
    {"proximity-count", make_volumetric<ProximityCountPlanner>},
    {"average-entropy", make_volumetric<AverageEntropyPlanner>},
};

}  // namespace

std::vector<std::string> view_planner_names() {
  std::vector<std::string> names;
  for (const Registered& p : kPlanners) names.emplace_back(p.name);
  return names;
}

std::unique_ptr<ViewPlanner> make_view_planner(const std::string& name,
                                               const ViewPlannerSetup& setup) {
  for (const Registered& p : kPlanners)
    if (name == p.name) return p.make(setup);
  throw std::invalid_argument("no view planner named '" + name + "'");
}

ViewSpace view_space_for(const ViewPlannerSetup& setup) {
  if (setup.nbv.sphere_radii_m.empty())
    return ViewSpace::for_object(setup.object_bbox, setup.scanner);
  return ViewSpace(setup.object_bbox.center(), setup.nbv.sphere_radii_m);
}

std::vector<Viewpoint> centre_facing_views(const ViewSpace& space,
                                           std::span<const std::size_t> visited) {
  std::vector<Viewpoint> views;
  views.reserve(space.position_count());
  for (int s = 0; s < space.sphere_count(); ++s)
    for (int ip = 0; ip < kViewBins; ++ip)
      for (int jp = 0; jp < kViewBins; ++jp) {
        const ViewIndex index{s, ip, jp, kViewBins - 1 - ip, (jp + kViewBins / 2) % kViewBins};
        const std::size_t flat = ViewTensor::index(index);
        if (std::binary_search(visited.begin(), visited.end(), flat)) continue;
        views.push_back(space.viewpoint(index, 0));
      }
  return views;
}

ViewPlannerStage::ViewPlannerStage(std::unique_ptr<ViewPlanner> planner,
                                   BufferKey<TargetSet> targets_buffer)
    : planner_(std::move(planner)), targets_buffer_(targets_buffer) {
  if (!planner_) throw std::invalid_argument("ViewPlannerStage: no planner");
}

void ViewPlannerStage::run(BufferStore& buffers) {
  planner_->rank(buffers.get(targets_buffer_), buffers.get(buffer::kMap),
                 buffers.get(buffer::kVisitedViews).flat_indices,
                 &buffers.get(buffer::kViews));
}

std::size_t view_positions_in_reach(const Scene& scene, std::size_t enough) {
  const ViewSpace space = ViewSpace::for_object(scene.object_bbox, scene.scanner);
  std::size_t found = 0;
  for (const Viewpoint& v : centre_facing_views(space, {})) {
    if (found >= enough) break;
    if (view_configurations(scene.robot, scene.scanner.X_FS, v.position_W, v.axis_W, 8, 0, nullptr,
                            nullptr) > 0)
      ++found;
  }
  return found;
}

void require_object_in_reach(const Scene& scene) {
  // Without the UR family's geometry there is no inverse kinematics to ask (the planners find no
  // view configuration at all); such an arm is not judged here.
  if (!has_ur_geometry(scene.robot.dh) || view_positions_in_reach(scene) > 0) return;
  const ViewSpace space = ViewSpace::for_object(scene.object_bbox, scene.scanner);
  char radii[64];
  std::snprintf(radii, sizeof radii, "%.2f to %.2f m", space.radii_m().front(),
                space.radii_m().back());
  throw InputError(scene.file.string(), "/object_bbox",
                   "out of the arm's reach: from none of the " +
                       std::to_string(space.position_count()) +
                       " view positions around it (spheres of " + radii +
                       " about its centre) can the scanner look at its centre with the joints "
                       "within their limits");
}

}  // namespace insitu
