// Registration entry points of the pammorph_mj plugin library.
#ifndef PAMMORPH_NATIVE_PLUGINS_H_
#define PAMMORPH_NATIVE_PLUGINS_H_

void pm_register_pam(void);     // pammorph.pam (pam.c)
void pm_register_spring(void);  // pammorph.spring (spring.c)
void pm_register_skin(void);    // pammorph.skin (skin.c)

#endif  // PAMMORPH_NATIVE_PLUGINS_H_
