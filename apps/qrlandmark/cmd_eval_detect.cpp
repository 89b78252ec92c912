// `qrlandmark eval detect`: the detector against its peers (AprilTag 3, zxing-cpp alone) on rendered
// sweeps of distance, viewing angle, blur, noise and background; CSV, plots and a Markdown summary.
//
// Exit codes: 0 done; 1 runtime failure (a failed write); 2 usage error (bad flag value).
#include <algorithm>
#include <atomic>
#include <chrono>
#include <exception>
#include <iostream>
#include <memory>
#include <mutex>
#include <opencv2/core.hpp>
#include <string>
#include <thread>
#include <vector>

#include "cli.hpp"
#include "eval_detect.hpp"
#include "qrlandmark/common.hpp"

namespace {

namespace ed = qrl::evaldetect;

struct Flags {
  std::string output = "eval-detect";
  int images_per_cell = 20;
  int false_positive_images = 1000;
  std::uint64_t seed = 1;
  bool quick = false;
  int threads = 1;
  bool no_plots = false;
  int save_images = 0;
  int optics_supersampling = 1;
};

void run(Flags f, bool images_given, bool fp_given) {
  if (f.quick) {
    if (!images_given) f.images_per_cell = 3;
    if (!fp_given) f.false_positive_images = 20;
  }
  if (f.images_per_cell < 1 || f.images_per_cell > 10000) throw qrl::UsageError("--images-per-cell must be in 1..10000");
  if (f.false_positive_images < 0 || f.false_positive_images > 1000000) {
    throw qrl::UsageError("--false-positive-images must be in 0..1000000");
  }
  if (f.threads < 1 || f.threads > 64) throw qrl::UsageError("--threads must be in 1..64");
  if (f.output.empty()) throw qrl::UsageError("--output must not be empty");

  if (f.save_images < 0) throw qrl::UsageError("--save-images must be >= 0");
  if (f.optics_supersampling < 1 || f.optics_supersampling > 8) {
    throw qrl::UsageError("--optics-supersampling must be in 1..8");
  }
  ed::Plan plan = ed::make_plan(f.quick, f.images_per_cell, f.false_positive_images, f.seed);
  plan.optics_supersampling = f.optics_supersampling;
  plan.save_images = f.save_images;
  plan.save_dir = std::filesystem::path(f.output) / "images";
  std::error_code ec;
  std::filesystem::create_directories(f.save_images > 0 ? plan.save_dir : std::filesystem::path(f.output), ec);
  if (ec) throw qrl::Error(f.output + ": cannot create the output folder: " + ec.message());
  if (!ed::Evaluator::have_apriltag()) qrl::cli::warn("built without AprilTag: its columns stay empty");
  // One OpenCV thread per worker: times are single-threaded like the benchmark's, and workers do not
  // compete with OpenCV's own pool.
  cv::setNumThreads(1);

  // Jobs: one per cell, then the false-positive images in chunks; taken dynamically by the workers.
  constexpr int kChunk = 25;
  const int n_cells = static_cast<int>(plan.cells.size());
  const int n_chunks = (plan.false_positive_images + kChunk - 1) / kChunk;
  const int n_jobs = n_cells + n_chunks;
  std::vector<std::vector<ed::ImageRecord>> cells(plan.cells.size());
  std::vector<ed::FalsePositiveRecord> fps(static_cast<std::size_t>(plan.false_positive_images));
  std::atomic<int> next{0}, done{0};
  std::atomic<bool> failed{false};
  std::exception_ptr error;
  std::mutex mutex;
  const auto t0 = std::chrono::steady_clock::now();
  auto seconds = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };
  std::cerr << "eval detect: " << plan.cells.size() << " cells x " << plan.images_per_cell << " images, "
            << plan.false_positive_images << " clutter images, " << f.threads << " thread(s)\n";

  auto worker = [&] {
    try {
      ed::Evaluator ev;
      for (int j = next++; j < n_jobs && !failed; j = next++) {
        if (j < n_cells) {
          auto& out = cells[static_cast<std::size_t>(j)];
          for (int i = 0; i < plan.images_per_cell; ++i) out.push_back(ev.evaluate(plan, j, i));
        } else {
          const int first = (j - n_cells) * kChunk;
          for (int i = first; i < std::min(first + kChunk, plan.false_positive_images); ++i) {
            fps[static_cast<std::size_t>(i)] = ev.false_positive(plan, i);
          }
        }
        const int d = ++done;
        if (d * 20 / n_jobs != (d - 1) * 20 / n_jobs) {  // every 5%
          std::lock_guard lock(mutex);
          std::cerr << "eval detect: " << d << "/" << n_jobs << " jobs, " << static_cast<int>(seconds()) << " s\n";
        }
      }
    } catch (...) {
      std::lock_guard lock(mutex);
      if (!error) error = std::current_exception();
      failed = true;
    }
  };
  std::vector<std::thread> pool;
  for (int t = 0; t < f.threads; ++t) pool.emplace_back(worker);
  for (auto& t : pool) t.join();
  if (error) std::rethrow_exception(error);

  std::string cmd = "qrlandmark eval detect -o " + f.output + " --images-per-cell " + std::to_string(f.images_per_cell) +
                    " --false-positive-images " + std::to_string(f.false_positive_images) + " --seed " +
                    std::to_string(f.seed) + " --threads " + std::to_string(f.threads) + (f.quick ? " --quick" : "") +
                    (f.no_plots ? " --no-plots" : "") +
                    (f.save_images ? " --save-images " + std::to_string(f.save_images) : "") +
                    (f.optics_supersampling > 1 ? " --optics-supersampling " + std::to_string(f.optics_supersampling) : "");
  const ed::Report rep = ed::write_report(f.output, plan, cells, fps, ed::Evaluator::have_apriltag(), !f.no_plots, cmd,
                                          seconds(), f.threads);
  for (const auto& w : rep.warnings) qrl::cli::warn(w);
  std::cout << rep.summary_markdown;
  std::cout << "\nwrote";
  for (const auto& p : rep.written) std::cout << " " << p.string();
  std::cout << "\n";
}

const qrl::cli::Registrar registrar(80, [](CLI::App& root) {
  CLI::App& eval = qrl::cli::group(root, "eval", "Evaluations writing CSV");
  auto f = std::make_shared<Flags>();
  CLI::App* cmd = eval.add_subcommand(
      "detect",
      "The detector against AprilTag 3 and zxing-cpp on rendered sweeps (distance x yaw, blur, noise, clutter): "
      "CSV per cell and per image, false positives on clutter, plots and a Markdown summary");
  cmd->add_option("-o,--output", f->output, "Output folder")->capture_default_str();
  auto* images = cmd->add_option("--images-per-cell", f->images_per_cell, "Jittered images per cell (--quick: 3)")
                     ->capture_default_str();
  auto* fp = cmd->add_option("--false-positive-images", f->false_positive_images,
                             "Landmark-free clutter images for the false-positive count (--quick: 20)")
                 ->capture_default_str();
  cmd->add_option("--seed", f->seed, "Seed of every random choice (payloads, poses, clutter, noise)")
      ->capture_default_str();
  cmd->add_flag("--quick", f->quick, "A small subset (4 distances, 5 series) for a smoke test");
  cmd->add_option("--threads", f->threads, "Worker threads over cells")->capture_default_str();
  cmd->add_flag("--no-plots", f->no_plots, "Do not run gnuplot");
  cmd->add_option("--optics-supersampling", f->optics_supersampling,
                  "Blur on a grid K times finer than the pixels, before they integrate (as in a camera; 1: on the "
                  "finished pixels)")
      ->capture_default_str();
  cmd->add_option("--save-images", f->save_images,
                  "Debugging: save the first N images of every cell (landmark and tag) as PNG in OUTPUT/images")
      ->capture_default_str();
  cmd->callback([f, images, fp] { run(*f, images->count() > 0, fp->count() > 0); });
});

}  // namespace
