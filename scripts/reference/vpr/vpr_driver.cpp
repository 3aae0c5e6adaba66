// Standalone driver for the VPR reference (PRBonn/vpr_relocalization, DH variant).
//
// Written for this project; it contains none of the reference's code. It links
// the reference's own algorithm sources (online localizer, successor manager,
// dimensions hashing, online database, CnnFeature) compiled unmodified from the
// fetched snapshot, and replaces only the two apps' front ends, which need
// yaml-cpp (config parsing) and Qt/OpenCV (visualisation):
//
//   vpr_driver hash  REF_DIR/ HASH_TXT
//       what apps/hash_features/hash_features.cpp does: read every reference
//       feature with CnnFeature::loadFromFile (mid-range binarisation), build
//       the inverted index with DimensionsHashing::hashFeatures, write it with
//       DimensionsHashing::saveIndex.
//
//   vpr_driver match REF_DIR/ QU_DIR/ INDEX FAN_OUT EXPANSION_RATE
//                    NON_MATCH_COST QUERY_SIZE SIM_PLACES PATH_OUT ONLINE_OUT
//       what apps/feature_based_matching/feature_based_matching_dh_no_vis.cpp
//       does (DimensionsHashing::loadIndex(INDEX) + weightIndex(refSize), Cnn_Feature,
//       buffer size 100, SuccessorManager with similar places, OnlineLocalizer),
//       with OnlineLocalizer::run() unrolled into its own loop of
//       processImage() calls so that the best hypothesis after every query can
//       be written to ONLINE_OUT ("quId refId status" per line). PATH_OUT gets
//       OnlineLocalizer::printPath (the app's matches file).
//       SIM_PLACES may name a file that does not exist (no similar places).
//       INDEX = "memory" builds the index in memory instead, exactly as the
//       hash mode does (hashFeatures over the reference features), skipping the
//       text round trip saveIndex -> loadIndex. That round trip is not exact in
//       the reference: loadIndex reads past the last id of each line into an
//       uninitialised int (it duplicates the last id of every line here) and
//       parses the file's final empty line into the previous line's bin (that
//       bin ends up empty); see README.md next to the fixtures.
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "database/list_dir.h"
#include "database/online_database.h"
#include "features/cnn_feature.h"
#include "online_localizer/online_localizer.h"
#include "relocalizers/dimensions_hashing.h"
#include "successor_manager/successor_manager.h"

static int run_hash(const std::string &ref_dir, const std::string &out) {
  std::vector<std::string> names = listDir(ref_dir);
  std::vector<iBinarizableFeature::Ptr> feats;
  for (const std::string &n : names) {
    iBinarizableFeature::Ptr f(new CnnFeature);
    f->loadFromFile(n);
    feats.push_back(f);
  }
  DimensionsHashing hasher;
  hasher.hashFeatures(feats);
  hasher.saveIndex(out);
  return 0;
}

static int run_match(char **a) {
  const std::string ref_dir = a[0], qu_dir = a[1], hash = a[2];
  const int fan_out = std::atoi(a[3]);
  const double rate = std::atof(a[4]);
  const double non_match = std::atof(a[5]);
  const int query_size = std::atoi(a[6]);
  const std::string sim_places = a[7], path_out = a[8], online_out = a[9];

  OnlineDatabase db;
  db.setRefFeaturesFolder(ref_dir);
  db.setQuFeaturesFolder(qu_dir);
  db.setBufferSize(100);
  db.setFeatureType(FeatureFactory::FeatureType::Cnn_Feature);
  if (!db.isSet()) return 2;
  auto dbPtr = std::make_shared<OnlineDatabase>(db);

  auto reloc = DimensionsHashing::Ptr(new DimensionsHashing);
  if (hash == "memory") {
    std::vector<iBinarizableFeature::Ptr> feats;
    for (const std::string &n : listDir(ref_dir)) {
      iBinarizableFeature::Ptr f(new CnnFeature);
      f->loadFromFile(n);
      feats.push_back(f);
    }
    reloc->hashFeatures(feats);
  } else {
    reloc->loadIndex(hash);
  }
  reloc->weightIndex(dbPtr->refSize());
  reloc->setDatabase(dbPtr);

  auto succ = std::make_shared<SuccessorManager>(SuccessorManager());
  succ->setFanOut(fan_out);
  succ->setDatabase(dbPtr);
  succ->setSimilarPlaces(sim_places);
  succ->setRelocalizer(reloc);

  OnlineLocalizer loc;
  loc.setQuerySize(query_size);
  loc.setSuccessorManager(succ);
  loc.setExpansionRate(rate);
  loc.setNonMatchingCost(non_match);
  if (!loc.isReady()) return 3;

  std::ofstream online(online_out.c_str());
  for (int qu = 0; qu < query_size; ++qu) {
    loc.processImage(qu);
    std::vector<PathElement> p = loc.getCurrentPath();
    const PathElement &b = p.front();
    online << b.quId << " " << b.refId << " " << (b.state == HIDDEN ? 0 : 1)
           << "\n";
    std::printf("[DRIVER] processed %d\n", qu);
  }
  online.close();
  loc.printPath(path_out);
  return 0;
}

int main(int argc, char **argv) {
  if (argc == 4 && std::string(argv[1]) == "hash") return run_hash(argv[2], argv[3]);
  if (argc == 12 && std::string(argv[1]) == "match") return run_match(argv + 2);
  std::fprintf(stderr,
               "usage: vpr_driver hash REF_DIR/ HASH_TXT\n"
               "       vpr_driver match REF_DIR/ QU_DIR/ INDEX|memory FAN_OUT "
               "EXPANSION_RATE NON_MATCH_COST QUERY_SIZE SIM_PLACES PATH_OUT "
               "ONLINE_OUT\n");
  return 1;
}
