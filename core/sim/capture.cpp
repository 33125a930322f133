#include "core/sim/capture.h"

#include "core/color/camera.h"
#include "core/sim/effects.h"
#include "core/util/error.h"

namespace skin {

CapturePair renderCapturePair(const SkinModel& model, const RigProfile& rig, const MapBundle& maps,
                              double whiteLevel, const JobContext& ctx) {
  const WavelengthGrid& g = model.grid();
  const Spectrum bb = rig.broadbandSpectrum(g);
  const Spectrum blue = rig.blueSpectrum(g);
  const CameraModel camera = CameraModel::load(rig.camera, g);
  // One normalisation for both shots: the perfect white's green under the broadband light.
  double green = 0;
  for (std::size_t i = 0; i < g.size(); ++i) green += camera.css[1][i] * bb.values[i];
  Eigen::MatrixXd wa(3, static_cast<Eigen::Index>(g.size())),
      wb(3, static_cast<Eigen::Index>(g.size()));
  for (std::size_t i = 0; i < g.size(); ++i)
    for (int c = 0; c < 3; ++c) {
      const double css = camera.css[c][i] * whiteLevel / green;
      wa(c, static_cast<Eigen::Index>(i)) = css * bb.values[i];
      wb(c, static_cast<Eigen::Index>(i)) =
          css * (rig.blueMixDelta * bb.values[i] + blue.values[i]);
    }
  CapturePair out;
  for (Image* img : {&out.broadband, &out.blueMix}) {
    img->width = maps.width;
    img->height = maps.height;
    img->channels = 3;
    img->channelNames = {"R", "G", "B"};
    img->pixels.assign(maps.pixelCount() * 3, 0.0f);
  }
  // Built at the first skin pixel: a frame with none builds no table.
  sim_detail::LazyTabulatedModel table(model);
  std::size_t built = 0;
  const auto &cm = maps.channel("Cm"), &betam = maps.channel("betam"), &ch = maps.channel("Ch"),
             &che = maps.channel("Che"), &mask = maps.channel("mask");
  JobContext work = ctx;
  if (work.stage.empty()) work.stage = "rendering";
  parallelFor(
      maps.pixelCount(),
      [&](std::size_t b, std::size_t e) {
        std::vector<double> r(g.size());
        const TabulatedSkinModel* fast = nullptr;
        for (std::size_t p = b; p < e; ++p) {
          if (mask[p] < 0.5f) continue;
          if (!fast) fast = &table.get(built);
          fast->reflectance(
              model.checkParameters({cm[p], betam[p], ch[p], che[p]}, RangePolicy::Clamp), r);
          const Eigen::Map<const Eigen::VectorXd> rv(r.data(), static_cast<Eigen::Index>(r.size()));
          const Eigen::Vector3d a = wa * rv, m = wb * rv;
          for (int c = 0; c < 3; ++c) {
            out.broadband.pixels[p * 3 + static_cast<std::size_t>(c)] = static_cast<float>(a[c]);
            out.blueMix.pixels[p * 3 + static_cast<std::size_t>(c)] = static_cast<float>(m[c]);
          }
        }
      },
      work);
  return out;
}

}  // namespace skin
