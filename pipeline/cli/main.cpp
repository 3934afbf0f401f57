// insitu: the command-line front end. It parses options and calls the pipeline; the exit status
// is 0 on success (whatever the termination reason), 2 for bad input, 1 for an internal failure.

#include <cstdio>
#include <exception>
#include <iostream>
#include <thread>

#include <CLI/CLI.hpp>

#include "pipeline/compare.h"
#include "pipeline/process_run.h"
#include "pipeline/scan_run.h"
#include "pipeline/scheduler.h"
#include "pipeline/stage_table.h"
#include "pipeline/sim/evaluate.h"
#include "pipeline/sim_driver.h"
#include "schemas/mesh_io.h"
#include "schemas/scene.h"
#include "schemas/error.h"
#include "stages/view_planner.h"

namespace {

constexpr int kExitInternal = 1;
constexpr int kExitBadInput = 2;

int default_threads() {
  const unsigned n = std::thread::hardware_concurrency();
  return n == 0 ? 1 : static_cast<int>(n);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "insitu: autonomous in-situ 3-D object modelling with a six-joint eye-in-hand arm "
      "(Torabi & Gupta, IJRR 2012)."};
  app.require_subcommand(1);

  insitu::ScanOptions scan;
  scan.threads = default_threads();
  CLI::App* scan_cmd = app.add_subcommand(
      "scan", "Run the autonomous modelling loop on the simulated arm and scanner of a scene.");
  scan_cmd->add_option("scene", scan.scene_file, "Scene file (JSON, contract section 2)")
      ->required();
  scan_cmd->add_option("--out", scan.out_dir, "Output folder")->required();
  scan_cmd->add_option("--planner", scan.planner, "View planner")
      ->capture_default_str()
      ->check(CLI::IsMember(insitu::view_planner_names()));
  scan_cmd->add_option("--max-scans", scan.max_scans, "Stop after this many scans")
      ->capture_default_str()
      ->check(CLI::Range(1, 100000));
  scan_cmd->add_option("--complete-targets", scan.complete_targets,
                       "The model is complete when at most this many targets are left")
      ->capture_default_str()
      ->check(CLI::Range(0, 1000000));
  scan_cmd->add_option("--modeling-stop-scans", scan.modeling_stop_scans,
                       "This many modeling scans in a row that each grew the model by less than "
                       "--modeling-stop-fraction of its size end the run (no_progress); 0: never; "
                       "default: 4 for the torabi planner, 0 for the others")
      ->check(CLI::Range(0, 100000));
  scan_cmd->add_option("--modeling-stop-fraction", scan.modeling_stop_fraction,
                       "The share of the model's points a modeling scan must add to pay")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 0.999999));
  scan_cmd->add_option("--min-view-fraction", scan.min_view_fraction,
                       "The paper's 15% rule: a modeling viewpoint is worth visiting only if it "
                       "sees more than this share of the targets planned for")
      ->capture_default_str();
  scan_cmd->add_option("--second-tier-fraction", scan.second_tier_fraction,
                       "When no such viewpoint is reachable, try those that see more than this "
                       "share of all the targets (the second tier); 0: off, the paper's rule "
                       "alone. Give both again with --resume")
      ->capture_default_str();
  scan_cmd->add_option("--seed", scan.seed, "Seed of every random choice and of the simulator")
      ->capture_default_str();
  scan_cmd->add_option("--threads", scan.threads, "Worker threads (results do not depend on it)")
      ->capture_default_str()
      ->check(CLI::Range(1, 256));
  scan_cmd->add_flag("--quiet", scan.quiet, "No progress output");
  scan_cmd->add_flag("--serial-stages", scan.serial_stages,
                     "Run an iteration's stages one at a time (each still on --threads threads), "
                     "not side by side where the data allow; the scans are the same");
  scan_cmd->add_option("--executor", scan.executor_command,
                       "Driver command (run with /bin/sh -c) that moves the arm and takes the "
                       "scans, speaking schemas/executor_protocol.schema.json on stdin/stdout; "
                       "default: the built-in simulator");
  scan_cmd->add_option("--executor-timeout-s", scan.executor_timeout_s,
                       "Seconds the driver may take to answer one request")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  scan_cmd->add_option("--executor-tolerance-deg", scan.executor_tolerance_deg,
                       "A motion that ends farther than this from the commanded configuration on "
                       "some joint stops the run (a fault in report.json)")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  scan_cmd->add_flag("--refine-poses", scan.refine_poses,
                     "After each scan, re-estimate the poses of all the scans that saw the object "
                     "together (multi-view refinement) and integrate the model again at them; "
                     "give it again with --resume");
  scan_cmd->add_option("--view-order", scan.view_order,
                       "Among the reachable modeling views that clear the 15% rule, take the one "
                       "with the most targets per second of robot time (travel) or the most "
                       "targets (paper)")
      ->capture_default_str()
      ->check(CLI::IsMember({"travel", "paper"}));
  scan_cmd->add_option("--exploration", scan.exploration,
                       "When no modeling view is reachable: aimed (also look along the likely "
                       "paths to free views the roadmap cannot reach yet, from views aimed by the "
                       "wrist, never again from a view that did not pay, and stop when "
                       "exploration stops paying) or paper (the paper's MER view over the "
                       "roadmap's nodes)")
      ->capture_default_str()
      ->check(CLI::IsMember({"aimed", "paper"}));
  scan_cmd->add_flag("--no-path-simplify{false}", scan.simplify_paths,
                     "Execute the roadmap's paths as they are (the paper's), without shortening "
                     "them within the known-free space first");
  scan_cmd->add_option("--targets", scan.targets,
                       "What the views are planned for: boundary (the paper's targets at range "
                       "jumps and image borders, and targets where the model's surface ends "
                       "without one) or paper (the paper's alone)")
      ->capture_default_str()
      ->check(CLI::IsMember({"boundary", "paper"}));
  CLI::Option* part_tier = scan_cmd->add_flag(
      "--part-tier", scan.part_tier,
      "A third tier of the view rule: when neither the 15% rule nor its second tier finds a "
      "reachable view, apply the 15% rule to each part of the targets (one side of one region) "
      "in turn, largest first; more complete models of large objects, at more compute");
  CLI::Option* baseline = scan_cmd->add_flag(
      "--baseline", scan.baseline,
      "The paper-faithful loop that robot times are measured against: --exploration paper "
      "--view-order paper --no-path-simplify --modeling-stop-scans 0 --targets paper");
  for (const char* name : {"--exploration", "--view-order", "--no-path-simplify",
                           "--modeling-stop-scans", "--targets"})
    baseline->excludes(scan_cmd->get_option(name));
  baseline->excludes(part_tier);
  scan_cmd->add_flag("--resume", scan.resume,
                     "Continue the run recorded in OUT/dataset (a killed run): re-process its "
                     "scans, restore the arm and the planner, then plan on; --max-scans counts "
                     "the recorded scans too. Without a dataset in OUT, start afresh");

  insitu::CompareOptions compare;
  compare.threads = default_threads();
  CLI::App* compare_cmd = app.add_subcommand(
      "compare",
      "Run every scene x planner x seed as its own scan (OUT/runs/<scene>-<planner>-<seed>/), "
      "then write OUT/compare.md, compare.csv, runs.csv and a coverage plot per scene.");
  compare_cmd->add_option("scenes", compare.scenes,
                          "Scene files (JSON, contract section 2), or folders of them (their "
                          "*.json)");
  compare_cmd->add_option("--planners", compare.planners,
                          "Planners, comma-separated (default: scan's, torabi; with --merge: every "
                          "planner in OUT/runs)")
      ->delimiter(',')
      ->check(CLI::IsMember(insitu::compare_planner_names()));
  compare_cmd->add_option("--seeds", compare.seeds, "Seeds 1..N for every scene and planner")
      ->capture_default_str()
      ->check(CLI::Range(1, 100000));
  compare_cmd->add_option("--out", compare.out_dir, "Output folder")->required();
  compare_cmd->add_option("--max-scans", compare.max_scans, "Passed to every scan")
      ->capture_default_str()
      ->check(CLI::Range(1, 100000));
  compare_cmd->add_option("--exploration", compare.exploration,
                          "Passed to every scan (aimed or paper; default: scan's)")
      ->check(CLI::IsMember({"aimed", "paper"}));
  compare_cmd->add_option("--threads", compare.threads, "Passed to every scan")
      ->capture_default_str()
      ->check(CLI::Range(1, 256));
  compare_cmd->add_flag("--list", compare.list,
                        "Print the run commands, one a line (for GNU parallel or a job array), "
                        "and run nothing");
  compare_cmd->add_flag("--merge", compare.merge,
                        "Build the tables from the finished run folders under OUT/runs; run "
                        "nothing");
  compare_cmd->add_flag("--quiet", compare.quiet, "No progress output");

  insitu::ProcessOptions process;
  process.threads = default_threads();
  CLI::App* process_cmd = app.add_subcommand(
      "process", "Rebuild the model, mesh and map from a recorded dataset (no simulator).");
  process_cmd->add_option("dataset", process.dataset_dir, "Dataset folder (contract section 5)")
      ->required();
  process_cmd->add_option("--out", process.out_dir, "Output folder")->required();
  process_cmd->add_option("--threads", process.threads, "Worker threads (results do not depend on it)")
      ->capture_default_str()
      ->check(CLI::Range(1, 256));
  process_cmd->add_flag("--quiet", process.quiet, "No progress output");
  process_cmd->add_flag("--refine-poses", process.refine_poses,
                        "Re-estimate the scans' poses together after each scan, as scan "
                        "--refine-poses does");
  process_cmd->add_option("--targets", process.targets,
                          "The targets reported after each scan, as scan --targets")
      ->capture_default_str()
      ->check(CLI::IsMember({"boundary", "paper"}));

  std::filesystem::path evaluate_scene, evaluate_model;
  double tolerance_m = 0.005;
  CLI::App* evaluate_cmd = app.add_subcommand(
      "evaluate", "Score a model against a scene's objects; prints one JSON object on stdout.");
  evaluate_cmd->add_option("scene", evaluate_scene, "Scene file with the ground-truth objects")
      ->required();
  evaluate_cmd->add_option("model", evaluate_model, "Model point cloud (PLY, e.g. model.ply)")
      ->required();
  evaluate_cmd->add_option("--tolerance-m", tolerance_m,
                           "A surface sample is covered if a model point lies this close")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);

  insitu::SimDriverOptions sim_driver;
  CLI::App* sim_driver_cmd = app.add_subcommand(
      "sim-driver",
      "Serve a scene's simulated arm and scanner over the external executor protocol on "
      "stdin/stdout (the reference driver for scan --executor).");
  sim_driver_cmd->add_option("scene", sim_driver.scene_file, "Scene file (JSON, contract section 2)")
      ->required();
  sim_driver_cmd->add_option("--seed", sim_driver.seed, "Seed of the simulator")->capture_default_str();
  sim_driver_cmd->add_option("--scan-dir", sim_driver.scan_dir,
                             "Folder for the scan PNGs (default: a temporary folder, removed at exit)");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);  // prints help or the error
    return code == 0 ? 0 : kExitBadInput;
  }

  try {
    if (evaluate_cmd->parsed()) {
      const insitu::Scene scene = insitu::load_scene(evaluate_scene);
      const insitu::PointSet model = insitu::load_ply_points(evaluate_model);
      const insitu::Evaluation evaluation = insitu::evaluate_model(scene, model, tolerance_m);
      std::cout << insitu::to_json(evaluation).dump(2) << "\n";
    }
    if (process_cmd->parsed()) {
      const insitu::RunReport report = insitu::run_process(process);
      if (!process.quiet)
        std::cerr << insitu::format_table1(insitu::table1(report), report.scans.size())
                  << "insitu process: " << report.scans.size() << " scan(s); wrote "
                  << process.out_dir.string() << "\n";
    }
    if (compare_cmd->parsed()) {
      std::error_code ec;
      compare.insitu_binary = std::filesystem::read_symlink("/proc/self/exe", ec);
      if (ec) compare.insitu_binary = std::filesystem::absolute(argv[0]);
      return insitu::run_compare(compare);
    }
    if (sim_driver_cmd->parsed()) return insitu::run_sim_driver(sim_driver, std::cin, std::cout);
    if (scan_cmd->parsed()) {
      const insitu::RunReport report = insitu::run_scan(scan);
      if (!scan.quiet) {
        std::cerr << insitu::format_table1(insitu::table1(report), report.scans.size());
        std::cerr << "insitu scan: " << report.scans.size() << " scan(s), termination "
                  << insitu::to_string(report.termination) << " (" << report.termination_detail
                  << ")";
        if (!report.scans.empty() && report.scans.back().coverage)
          std::cerr << "; coverage " << *report.scans.back().coverage;
        std::cerr << "; wrote " << scan.out_dir.string() << "\n";
      }
    }
    return 0;
  } catch (const insitu::InputError& e) {
    std::cerr << "insitu: error: " << e.what() << "\n";
    return kExitBadInput;
  } catch (const insitu::StageError& e) {
    // A stage's own exception travels nested; bad input found inside a stage is still exit 2.
    try {
      e.rethrow_nested();
    } catch (const insitu::InputError& inner) {
      std::cerr << "insitu: error: " << inner.what() << "\n";
      return kExitBadInput;
    } catch (...) {
    }
    std::cerr << "insitu: internal error: " << e.what() << "\n";
    return kExitInternal;
  } catch (const std::exception& e) {
    std::cerr << "insitu: internal error: " << e.what() << "\n";
    return kExitInternal;
  }
}
