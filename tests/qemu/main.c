/* Runs the exported actor (NET_HEADER) on the observations of OBS_HEADER
   and prints each action vector, one line each, through semihosting. With
   CALLS defined, calls policy_act that many times and prints nothing (for
   counting instructions). */
#include <stdio.h>
#include NET_HEADER
#include OBS_HEADER

int main(void) {
    float a[CAT_NET_ACT_DIM];
    int i;
#ifdef CALLS
    for (i = 0; i < CALLS; ++i) policy_act(cat_obs[0], a);
    return 0;
#else
    int j;
    for (i = 0; i < CAT_OBS_COUNT; ++i) {
        policy_act(cat_obs[i], a);
        for (j = 0; j < CAT_NET_ACT_DIM; ++j) printf("%.9g ", (double)a[j]);
        printf("\n");
    }
    return 0;
#endif
}
