// tl_gui: start a TORCS 1.3.7 race in GUI mode without menus, for torcs-lerobot's camera.
//
// Stock TORCS renders only in GUI mode, and its GUI starts at the main menu: a race needs key
// presses. This small library is preloaded (LD_PRELOAD) into our own torcs-bin processes only; it
// replaces libclient's `TorcsEntry` (called by main() after the GLUT window is created) with one that,
// at the window's first display (once GLUT has sized it: TORCS's views take their size from it),
// loads the race file named by TL_GUI_RACE exactly as the menus would (ReInit, the race file, results,
// state EVENT_INIT), then switches the race engine to its "results only" display mode. That mode
// runs the simulation without pacing it to the wall clock and without drawing; our robot (tl_scr)
// draws the scene itself, once per control step that needs a frame, through the graphics module
// TORCS loaded (see render_frame in tl_scr.cpp). The system's TORCS files stay untouched.
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <GL/glut.h>
#include <plib/ssg.h>

#include <raceman.h>
#include <tgf.h>

// libraceengine / libtgfclient functions (C++ linkage; TORCS ships no headers for them).
extern tRmInfo* ReInfo;
void ReInit(void);
void ReInitResults(void);
void ReStateApply(void* state);
void GfInitClient(void);

namespace {

void start_race() {
  const char* race = getenv("TL_GUI_RACE");
  ReInit();
  ReInfo->params = GfParmReadFile(race, GFPARM_RMODE_STD);
  if (ReInfo->params == nullptr) {
    fprintf(stderr, "tl_gui: cannot read the race file %s\n", race);
    exit(1);
  }
  const char* base = strrchr(race, '/') ? strrchr(race, '/') + 1 : race;
  ReInfo->_reFilename = strndup(base, strcspn(base, "."));
  ReInfo->_reName = GfParmGetStr(ReInfo->params, RM_SECT_HEADER, RM_ATTR_NAME, "");
  ReInitResults();
  // Loads the track and cars (3D included), starts the drivers (our robot waits for its client
  // here) and activates the race screen; returns when the race loop hands over to GLUT.
  ReStateApply((void*)RE_STATE_EVENT_INIT);
  ReInfo->_displayMode = RM_DISP_MODE_NONE;  // no wall-clock pacing, no drawing by TORCS itself
  printf("tl_gui: race running\n");
  fflush(stdout);
}

}  // namespace

void TorcsEntry(void) {
  const char* race = getenv("TL_GUI_RACE");
  if (race == nullptr || *race == 0) {
    fprintf(stderr, "tl_gui: TL_GUI_RACE (the race file) is not set\n");
    exit(1);
  }
  ssgInit();
  GfInitClient();
  glutDisplayFunc(start_race);  // the race screen installs its own display function
}
