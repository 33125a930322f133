#pragma once
// The simulator's internals (core/sim only): one function per effect, applied to the shots in
// the order of effectOrder() by simulate.cpp, and the tabulated model its stages share.
#include <Eigen/Core>
#include <functional>
#include <mutex>
#include <optional>
#include <vector>

#include "core/sim/simulate.h"

namespace skin::sim_detail {

using Weights = Eigen::Matrix<double, 3, Eigen::Dynamic>;

// The tabulated skin model, built on the first call of get() and shared from then on: by the
// render LUT and the pixels of a simulation, its chart shot, and every shot of a chart series.
// A simulation with no skin to render (a chart) builds none. Safe to call from parallel loops.
class LazyTabulatedModel {
 public:
  explicit LazyTabulatedModel(const SkinModel& model) : model_(model) {}
  // The build is counted in `built` (by the one thread that builds it).
  const TabulatedSkinModel& get(std::size_t& built) {
    std::call_once(once_, [&] {
      table_.emplace(model_);
      ++built;
    });
    return *table_;
  }

 private:
  const SkinModel& model_;
  std::once_flag once_;
  std::optional<TabulatedSkinModel> table_;
};

// simulate(scene, model, subject) with the caller's tabulated model, the subject moved into the
// result's truth. `chartFrame`: the chart shot, whose ColorChecker is painted in the colorchecker
// effect's place but is not that effect.
SimResult simulateWith(const Scene& scene, const SkinModel& model, MapBundle subject,
                       LazyTabulatedModel& table, const JobContext& ctx, bool chartFrame = false);

// The subject's maps, looked up once rather than per pixel.
struct SubjectMaps {
  const std::vector<float>&cm, &betam, &ch, &che, &mask;
  const std::vector<float>* vein;  // null when absent
  const std::vector<float>* tattoo;
  explicit SubjectMaps(const MapBundle& m)
      : cm(m.channel("Cm")),
        betam(m.channel("betam")),
        ch(m.channel("Ch")),
        che(m.channel("Che")),
        mask(m.channel("mask")),
        vein(optional(m, "vein")),
        tattoo(optional(m, "tattoo")) {}
  SkinParameters at(std::size_t p) const { return {cm[p], betam[p], ch[p], che[p]}; }
  double veinAt(std::size_t p) const { return vein ? (*vein)[p] : 0.0; }
  double tattooAt(std::size_t p) const { return tattoo ? (*tattoo)[p] : 0.0; }
  bool foreign(std::size_t p) const { return veinAt(p) > 0 || tattooAt(p) > 0; }

 private:
  static const std::vector<float>* optional(const MapBundle& m, const char* name) {
    const auto it = m.channels.find(name);
    return it == m.channels.end() ? nullptr : &it->second;
  }
};

// What every effect reads; each writes only the result's shots, truth, counters and chart.
struct EffectInput {
  const Scene& scene;
  const SkinModel& model;
  const MapBundle& subject;  // the result's truth (paintChart zeroes its mask under the chart)
  const SubjectMaps& maps;
  const std::vector<Weights>& weights;  // per shot: camera weights of its light
  double pitchMm;                       // the subject's pixel pitch
};

// Applies one effect, counting what it did (shots, pixels, blurs, draws) as it does it. An
// effect with nothing to act on or a strength of zero returns at once and counts nothing.
using EffectStep = void (*)(const EffectInput& in, SimResult& out);
EffectStep effectStep(Effect e);

// Paints the ColorChecker into every shot (the colorchecker effect, and the chart shot's frame),
// calling shotDone with the pixels painted after each; sets out.chart and the truth's mask.
void paintChart(const EffectInput& in, SimResult& out,
                const std::function<void(std::size_t pixels)>& shotDone);

}  // namespace skin::sim_detail
