// Render time of one 640x480 frame (paper camera, one landmark), single thread: sharp and with
// 1 px defocus + noise sigma 3 (FIELD.md's peer conditions). Target: < 5 ms per frame.
//   qrl_bench --benchmark_filter=Render --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>

#include <opencv2/core.hpp>

#include "qrlandmark/common.hpp"
#include "qrlandmark/imaging.hpp"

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

}  // namespace
