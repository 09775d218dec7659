// Registers the library's plugins when MuJoCo loads it (mj_loadPluginLibrary).
#include <mujoco/mujoco.h>

#include "plugins.h"

mjPLUGIN_LIB_INIT(pammorph_mj_plugins) {
  pm_register_pam();
  pm_register_spring();
}
