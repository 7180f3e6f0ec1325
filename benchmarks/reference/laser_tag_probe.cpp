// A probe of the reference C++ DESPOT's LaserTag example (AdaCompNUS/despot), built by
// benchmarks/check_laser_tag.py against that source. It answers queries on stdin, one a line:
//   map ROOT_SEED     the map LaserTag() draws when the planner's root seed is ROOT_SEED
//                     (the planner seeds Random::RANDOM from it before building the model)
//   file PATH         build the model from a params file instead (fixed map)
//   T s a             the transition distribution: "T s a n s2 p s2 p ..."
//   Z obs s a         Pr(obs | s, a): "Z obs s a p"
//   R s a             the reward of (s, a)
// Written for adacorl; it only calls the reference's public interface.
#include <cstdio>
#include <iostream>
#include <sstream>
#include <string>
#include <despot/util/random.h>
#include <despot/util/seeds.h>
#include "laser_tag/laser_tag.h"

using namespace despot;

int main() {
    LaserTag* model = nullptr;
    std::string cmd;
    std::cout.precision(17);
    while (std::cin >> cmd) {
        if (cmd == "map" || cmd == "file") {
            if (cmd == "map") {
                unsigned root;
                std::cin >> root;
                Seeds::root_seed(root);
                Random::RANDOM = Random(Seeds::Next());
                model = new LaserTag();
            } else {
                std::string path;
                std::cin >> path;
                model = new LaserTag(path);
            }
            const Floor& f = model->floor();
            std::cout << "MAP " << f.num_rows() << " " << f.num_cols() << " " << f.NumCells() << "\n";
            for (int y = 0; y < f.num_rows(); y++) {
                for (int x = 0; x < f.num_cols(); x++)
                    std::cout << (f.GetIndex(x, y) < 0 ? '#' : '.');
                std::cout << "\n";
            }
        } else if (cmd == "T") {
            int s, a;
            std::cin >> s >> a;
            const std::vector<State>& d = model->TransitionProbability(s, a);
            std::cout << "T " << s << " " << a << " " << d.size();
            for (const State& n : d) std::cout << " " << n.state_id << " " << n.weight;
            std::cout << "\n";
        } else if (cmd == "Z") {
            unsigned long long obs;
            int s, a;
            std::cin >> obs >> s >> a;
            State* st = model->Allocate(s, 1.0);
            std::cout << "Z " << obs << " " << s << " " << a << " " << model->ObsProb(obs, *st, a) << "\n";
            model->Free(st);
        } else if (cmd == "R") {
            int s, a;
            std::cin >> s >> a;
            std::cout << "R " << s << " " << a << " " << model->Reward(s, a) << "\n";
        }
        std::cout.flush();
    }
    return 0;
}
