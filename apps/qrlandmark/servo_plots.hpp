// The plots of one closed-loop approach (the paper's figures 7-9 plus a top-down path), shared by
// `qrlandmark servo simulate` and `qrlandmark demo`: steps.csv, a gnuplot script, PNG and SVG.
#pragma once

#include <filesystem>
#include <string>

#include "qrlandmark/servo.hpp"
#include "qrlandmark/sim.hpp"

namespace qrl::cli {

// Every step of the run as CSV (the columns the plot script reads).
std::string csv_steps(const sim::Result& r);
// The gnuplot script of the plots (controls, camera_path_3d, image_corners, top_down; .png and .svg),
// reading steps.csv in the same folder.
std::string plot_script(const sim::Result& r, const sim::Scene& scene, std::size_t target, const servo::Setup& setup);
// Writes dir/plots.gp and runs gnuplot in `dir`; throws qrl::Error (naming dir/gnuplot.log) when it fails.
void run_gnuplot(const std::filesystem::path& dir, const std::string& script);

}  // namespace qrl::cli
