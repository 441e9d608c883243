#pragma once
/// Readers of the public WiFi fingerprint sets (../shared/data/wifi; each
/// folder's SOURCE.txt has the format) into RadioDataset. Bad rows throw
/// ParseError "file:line: what". Zip archives are extracted into the build
/// tree by CMake (file(ARCHIVE_EXTRACT)); these read the extracted files.

#include <string>

#include "iloc/core/session.h"
#include "iloc/core/ground_truth.h"
#include "iloc/radio/radio_dataset.h"

namespace iloc {

/// UJIIndoorLoc trainingData.csv / validationData.csv: WAP001..WAP520,
/// LONGITUDE, LATITUDE (m), FLOOR, BUILDINGID, ...; +100 = not heard.
RadioDataset ReadUjiIndoorLoc(const std::string& path);

/// SODIndoorLoc CSV: MAC1..MACn, ECoord, NCoord (m), FloorID, BuildingID,
/// ...; +100 (or -105 in the HCXY *_AP_Avg file) = not heard. With
/// `ap_positions` (ap_positions_derived.csv) the APs of `building` (e.g.
/// "CETC331"; empty = the name of the CSV's folder) get positions.
RadioDataset ReadSodIndoorLoc(const std::string& path, const std::string& ap_positions = "",
                              const std::string& building = "");

/// Mannheim (CRAWDAD) offline/online trace: one scan per line; only
/// access points (mode 3) are kept; a MAC twice in a scan is averaged; the
/// location is the position (orientations pooled). With
/// `ap_locations` (accessPointLocations.txt) those APs get positions.
RadioDataset ReadMannheim(const std::string& path, const std::string& ap_locations = "");

/// Feng et al. CSV: X, Y, AP1..AP5 RTT, AP1..AP5 RSS (dBm), LOS; -200 = not
/// heard. Coordinates are 0.6 m grid units (SOURCE.txt): scaled to metres.
/// With `ap_positions` (AP_position.txt) the scene named in the file name
/// (lecture_theatre, office, corridor) gets AP positions; in the corridor
/// scene AP1 is absent and the four positions are AP2..AP5.
RadioDataset ReadFeng(const std::string& path, const std::string& ap_positions = "");

/// Labelled scans from iloc sessions: each scan takes the position of the
/// last mark before it (a survey: mark, then scans at that spot); scans
/// before the first mark are skipped. With `truth`, APs get their true
/// positions.
RadioDataset RadioDatasetFromSessions(const std::vector<Session>& sessions,
                                      const GroundTruth* truth = nullptr);

}  // namespace iloc
