// Registers the library's plugins when MuJoCo loads it (mj_loadPluginLibrary).
#include <mujoco/mujoco.h>

#include "plugins.h"

mjPLUGIN_LIB_INIT(pammorph_mj_plugins) {
  pm_register_pam();
  pm_register_spring();
  pm_register_skin();
  pm_register_skinrom();
}

// the MuJoCo version whose headers the library was compiled against (mjVERSION_HEADER);
// pammorph_mj.core.plugins refuses to load the library into another MuJoCo (the structs differ)
__attribute__((visibility("default"))) int pammorph_mj_mujoco_version(void) {
  return mjVERSION_HEADER;
}
