// Render time of one 640x480 frame (paper camera, one landmark), single thread: sharp and with
// 1 px defocus + noise sigma 3 (FIELD.md's peer conditions). Target: < 5 ms per frame.
//   qrl_bench --benchmark_filter=Render --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>

#include <opencv2/core.hpp>

#include "qrlandmark/common.hpp"
#include "qrlandmark/imaging.hpp"
#include "qrlandmark/sim.hpp"

namespace {

using namespace qrl;

const std::string kPayload =
    "Ob_Mark:001fridge  060*070*180cup     ,bottle  ,milk    kitchen cold    ,white   ,tall    000";

// state.range(0): distance in cm; state.range(1): 0 sharp, 1 blur + noise.
void BM_Render(benchmark::State& state) {
  cv::setNumThreads(0);  // OpenCV's own filters single-threaded too
  const marker::Pattern pattern(kPayload);
  const camera::Camera cam = camera::paper_camera();
  const double distance = static_cast<double>(state.range(0)) / 100.0;
  // A typical, not a special, view: turned and tilted a little, off the centre.
  const imaging::SceneLandmark lm{
      &pattern, imaging::view_pose(distance, deg2rad(25), deg2rad(8), deg2rad(5), {23.3, -11.7})};
  imaging::RenderOptions o;
  if (state.range(1) == 1) {
    o.defocus_sigma_px = 1.0;
    o.noise_sigma = 3.0;
  }
  std::uint64_t seed = 0;
  for (auto _ : state) {
    o.seed = ++seed;
    benchmark::DoNotOptimize(imaging::render(cam, lm, o).image.data);
  }
  state.SetLabel(std::string(state.range(1) ? "blur 1 px + noise 3" : "sharp") + ", " +
                 std::to_string(distance).substr(0, 4) + " m");
}
BENCHMARK(BM_Render)
    ->ArgsProduct({{100, 300, 800}, {0, 1}})
    ->Unit(benchmark::kMillisecond)
    ->MeasureProcessCPUTime();

// The closed loop's frames (sim::Options::default_render: 2-4 samples per axis, defocus 0.4 px,
// noise 2, linear motion blur) at the distances of an approach; state.range(0) in cm.
void BM_RenderServo(benchmark::State& state) {
  cv::setNumThreads(0);
  const marker::Pattern pattern(kPayload);
  const camera::Camera cam = camera::paper_camera();
  const double distance = static_cast<double>(state.range(0)) / 100.0;
  const imaging::SceneLandmark lm{
      &pattern, imaging::view_pose(distance, deg2rad(20), deg2rad(3), deg2rad(1), {15.0, -6.0})};
  imaging::RenderOptions o = sim::Options::default_render();
  o.motion_blur_px = 1.5;  // what the loop's linear blur gives at ~0.2 m/s near the landmark
  o.motion_blur_angle_rad = 0.3;
  std::uint64_t seed = 0;
  for (auto _ : state) {
    o.seed = ++seed;
    benchmark::DoNotOptimize(imaging::render(cam, lm, o).image.data);
  }
  state.SetLabel(std::to_string(distance).substr(0, 4) + " m");
}
BENCHMARK(BM_RenderServo)->Arg(60)->Arg(100)->Arg(200)->Arg(400)->Unit(benchmark::kMillisecond)->MeasureProcessCPUTime();

}  // namespace
