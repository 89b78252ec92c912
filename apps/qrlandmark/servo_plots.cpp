// The plots of one closed-loop approach (servo_plots.hpp).
#include "servo_plots.hpp"

#include <cstdlib>
#include <sstream>

#include "qrlandmark/common.hpp"

namespace qrl::cli {

namespace fs = std::filesystem;

std::string csv_steps(const sim::Result& r) {
  std::ostringstream s;
  s.precision(7);
  s << "t,phase,x,y,yaw,est_x,est_y,est_yaw,detected,cmd_v,cmd_omega,v,omega,cam_x,cam_y,cam_z";
  for (int i = 1; i <= 4; ++i) s << ",u" << i << ",v" << i;
  s << ",corner_outside,phi_sigma\n";
  for (const sim::Step& st : r.steps) {
    s << st.t << ',' << st.phase << ',' << st.world_T_robot.x << ',' << st.world_T_robot.y << ','
      << st.world_T_robot.yaw << ',' << st.estimate.x << ',' << st.estimate.y << ',' << st.estimate.yaw << ','
      << (st.detected ? 1 : 0) << ',' << st.command.v << ',' << st.command.omega << ',' << st.applied.v << ','
      << st.applied.omega << ',' << st.camera_world.x() << ',' << st.camera_world.y() << ','
      << st.camera_world.z();
    for (const auto& c : st.corners_px) s << ',' << c.x() << ',' << c.y();
    s << ',' << (st.corner_outside ? 1 : 0) << ',' << st.phi_sigma << '\n';
  }
  return s.str();
}

void run_gnuplot(const fs::path& dir, const std::string& script) {
  const fs::path script_path = dir / "plots.gp";
  write_file_atomic(script_path, script);
  // String streams rather than `"literal" + std::string` (GCC 12's false -Wrestrict, bug 105329).
  std::ostringstream cmd;
  cmd << "cd '" << dir.string() << "' && gnuplot plots.gp 2> gnuplot.log";
  if (std::system(cmd.str().c_str()) != 0) {
    std::ostringstream why;
    why << "gnuplot failed (is gnuplot installed?); see " << (dir / "gnuplot.log").string();
    throw Error(why.str());
  }
}

// The plots of one run from steps.csv (the paper's figures 7-9, plus a top-down path).
std::string plot_script(const sim::Result& r, const sim::Scene& scene, std::size_t target,
                        const servo::Setup& setup) {
  std::ostringstream g;
  g.precision(6);
  const auto& lm = scene.landmarks[target].world_T_floor;
  const double h = setup.landmark_height, s = setup.geometry.side() / 2;
  // The landmark's square in the world: its face spans y_L in [-s, s], z in [h - s, h + s].
  auto corner = [&](double yl, double z) {
    const double c = std::cos(lm.yaw), sn = std::sin(lm.yaw);
    std::ostringstream o;
    o << lm.x - sn * yl << ',' << lm.y + c * yl << ',' << z;
    return o.str();
  };
  g << "set datafile separator ','\n";
  g << "$landmark << EOD\n"
    << corner(-s, h - s) << "\n" << corner(s, h - s) << "\n" << corner(s, h + s) << "\n" << corner(-s, h + s) << "\n"
    << corner(-s, h - s) << "\nEOD\n";
  g << "$desired << EOD\n";
  for (const auto& c : r.desired_corners_px) g << c.x() << ',' << c.y() << "\n";
  g << "EOD\n";
  const std::string terms[2][2] = {{"pngcairo size 900,600", ".png"}, {"svg size 900,600", ".svg"}};
  for (const auto& term : terms) {
    g << "set terminal " << term[0] << "\n";
    g << "set output 'controls" << term[1] << "'\nset title 'Control inputs'\nset xlabel 't (s)'\n"
      << "set ylabel 'v (m/s)'\nset y2label 'omega (rad/s)'\nset y2tics\nset grid\n"
      << "plot 'steps.csv' skip 1 using 1:12 with lines lw 2 title 'v', '' skip 1 using 1:13 axes x1y2 with lines lw 2 "
         "title 'omega'\nunset y2tics\nunset y2label\n";
    g << "set output 'camera_path_3d" << term[1] << "'\nset title 'Camera path (3-D)'\nset xlabel 'x (m)'\n"
      << "set ylabel 'y (m)'\nset zlabel 'z (m)'\nset view 60,30\nset view equal xyz\nset zrange [0:0.8]\n"
      << "splot 'steps.csv' skip 1 using 14:15:16 with lines lw 2 title 'camera', "
      << "$landmark using 1:2:3 with lines lw 3 lc rgb 'black' title 'landmark', "
      << "'steps.csv' every ::1::1 using 14:15:16 with points pt 7 ps 1.5 title 'initial'\n"
      << "set view noequal\nset autoscale\n";
    g << "set output 'image_corners" << term[1] << "'\nset title 'Image paths of the 4 corners'\n"
      << "set xlabel 'u (px)'\nset ylabel 'v (px)'\nset xrange [-0.5:" << setup.camera.width - 0.5 << "]\n"
      << "set yrange [" << setup.camera.height - 0.5 << ":-0.5]\nset size ratio -1\n"
      << "plot 'steps.csv' skip 1 using 17:18 with lines title 'P1', '' skip 1 using 19:20 with lines title 'P2', "
      << "'' skip 1 using 21:22 with lines title 'P3', '' skip 1 using 23:24 with lines title 'P4', "
      << "$desired using 1:2 with points pt 2 ps 3 lw 2 lc rgb 'red' title 'desired'\n"
      << "set autoscale\nset size noratio\n";
    g << "set output 'top_down" << term[1] << "'\nset title 'Top-down path'\nset xlabel 'x (m)'\n"
      << "set ylabel 'y (m)'\nset size ratio -1\n"
      << "plot 'steps.csv' skip 1 using 3:4 with lines lw 2 title 'robot', '' skip 1 using 14:15 with lines title "
         "'camera', $landmark using 1:2 with lines lw 4 lc rgb 'black' title 'landmark', "
      << "'-' using 1:2 with points pt 2 ps 2 lw 2 title 'goal'\n"
      << r.goal_world.x << ',' << r.goal_world.y << "\ne\nset size noratio\n";
  }
  return g.str();
}

}  // namespace qrl::cli
