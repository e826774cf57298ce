#ifndef RTR_PROTO_H
#define RTR_PROTO_H
#include "rtr.h"

#define RTR_MAX_TOKENS 120 /* a 240-byte line holds at most 120 tokens */

/* a decoded frame: token i is line[off[i]] .. +len[i]; tokens 2 .. 2+nwords-1 are bare
 * words, the rest key=value fields */
typedef struct {
    char *line;
    uint16_t seq;
    uint8_t event;
    uint8_t ntok, nwords, nfields;
    uint8_t off[RTR_MAX_TOKENS];
    uint8_t len[RTR_MAX_TOKENS];
} rtr_frame_t;
#define TOK(f, i) ((f)->line + (f)->off[i])

int rtr_decode(char *line, uint8_t n, rtr_frame_t *f);
int rtr_parse_int(const char *s, uint8_t n, int32_t lo, int32_t hi, int32_t *out);
int rtr_tok_is(const char *t, uint8_t n, const char *s);

typedef struct {
    char s[RTR_MAX_FRAME + 8];
    uint16_t n;
    uint8_t over;
} rtr_buf_t;

void b_init(rtr_buf_t *b);
void b_ch(rtr_buf_t *b, char c);
void b_str(rtr_buf_t *b, const char *s);
void b_mem(rtr_buf_t *b, const char *s, uint8_t n);
void b_u32(rtr_buf_t *b, uint32_t v);
void b_i32(rtr_buf_t *b, int32_t v);
void b_kv(rtr_buf_t *b, const char *k, int32_t v);
void b_ku(rtr_buf_t *b, const char *k, uint32_t v);
void b_ks(rtr_buf_t *b, const char *k, const char *s);
int b_finish(rtr_buf_t *b);
#endif
