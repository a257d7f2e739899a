// One control interval (10 MuJoCo steps of 2 ms) of gen3_shelf_to_table from a state SCvx predicted on the
// default plan's swing (docs/figures/swing/phantom_state.txt: q, qd, u), with the detection range MARGIN added
// to the contact surfaces' margin and gap as Scenario::Load does: prints the deepest contact per substep and
// the velocity after it. Build: g++ -O1 -o phantom docs/figures/swing/phantom_contact.cc -lmujoco
// Run: ./phantom configs/scenarios/gen3_shelf_to_table.xml docs/figures/swing/phantom_state.txt 0.08 (and 0.02, 0).
#include <mujoco/mujoco.h>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
// usage: one MODEL.xml XHAT_U_FILE MARGIN: one 10-substep interval from (q, qd) with u; prints the deepest contact
int main(int argc, char** argv) {
  char err[1000];
  mjModel* m = mj_loadXML(argv[1], nullptr, err, sizeof err);
  double R = std::atof(argv[3]);
  for (const char* g : {"shelf_board", "shelf_side_left", "shelf_side_right", "table_top"}) {
    int id = mj_name2id(m, mjOBJ_GEOM, g); m->geom_margin[id] += R; m->geom_gap[id] += R; }
  mjData* d = mj_makeData(m);
  std::ifstream in(argv[2]); int n = m->nu; double v[64];
  for (int i = 0; i < 3 * n; ++i) in >> v[i];
  for (int j = 0; j < n; ++j) { d->qpos[j] = v[j]; d->qvel[j] = v[n + j]; d->ctrl[j] = v[2 * n + j]; }
  for (int s = 0; s < 10; ++s) {
    mj_step(m, d);
    double md = 1e9; int which = -1;
    for (int c = 0; c < d->ncon; ++c) if (d->contact[c].dist < md) { md = d->contact[c].dist; which = c; }
    if (which >= 0) std::printf("substep %d: deepest %s-%s dist %.4f normal %.2f %.2f %.2f pos %.3f %.3f %.3f\n", s, mj_id2name(m, mjOBJ_GEOM, d->contact[which].geom1), mj_id2name(m, mjOBJ_GEOM, d->contact[which].geom2), md,
       d->contact[which].frame[0], d->contact[which].frame[1], d->contact[which].frame[2], d->contact[which].pos[0], d->contact[which].pos[1], d->contact[which].pos[2]);
  }
  std::printf("qvel after:"); for (int j = 0; j < n; ++j) std::printf(" %.3f", d->qvel[j]); std::printf("\n");
}
