#pragma once
// The simulator's effects (internal to core/sim): one function per effect, applied to the shots
// in the order of effectOrder() by simulate.cpp.
#include <Eigen/Core>
#include <vector>

#include "core/sim/simulate.h"

namespace skin::sim_detail {

using Weights = Eigen::Matrix<double, 3, Eigen::Dynamic>;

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
  const MapBundle& subject;
  const SubjectMaps& maps;
  const std::vector<Weights>& weights;  // per shot: camera weights of its light
  double pitchMm;                       // the subject's pixel pitch
};

// Applies one effect; false when it had nothing to act on (it then does not count as run).
using EffectStep = bool (*)(const EffectInput& in, SimResult& out);
EffectStep effectStep(Effect e);

}  // namespace skin::sim_detail
