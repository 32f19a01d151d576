/* Names of the controller a harness is built for: -DIWP_CONTROLLER=rac -DIWP_PRECISION_TAG=f32
 * and -include of its header (the build passes -include <prefix><c>_<p>.h); -DIWP_C_PREFIX=<prefix>
 * for another plant's controllers (its plant.spec.json's c_prefix, iwp_ by default). */
#ifndef IWP_CONTROLLER_SELECT_H
#define IWP_CONTROLLER_SELECT_H

#define IWP_CAT4_(a, b, c, d) a##b##c##d
#define IWP_CAT4(a, b, c, d) IWP_CAT4_(a, b, c, d)
#ifndef IWP_C_PREFIX
#define IWP_C_PREFIX iwp_
#endif
#define IWP_NAME(suffix) IWP_CAT4(IWP_C_PREFIX, IWP_CONTROLLER, IWP_CAT4(_, IWP_PRECISION_TAG, _, suffix), )

#define IWP_PARAMS IWP_NAME(params)
#define IWP_STATE IWP_NAME(state)
#define IWP_OUTPUT IWP_NAME(output)
#define IWP_REAL IWP_NAME(real)
#define IWP_DEFAULT_PARAMS IWP_NAME(default_params)
#define IWP_INIT IWP_NAME(init)
#define IWP_SET_PARAMS IWP_NAME(set_params)
#define IWP_STEP IWP_NAME(step)
#define IWP_STEP_COUNTS IWP_NAME(step_counts)

#endif /* IWP_CONTROLLER_SELECT_H */
