/* The drop-zone lease of docs/zone-lease.md, abstracted for SPIN.
 *
 * Three drones; each hosts a voter and a requester.  Time is a global tick that decrements every
 * countdown: a voter's promise lasts L ticks from the tick it grants; a requester counts a vote
 * good for G < L ticks from the tick it SENT the ask (the budget rides on the ask and the reply,
 * so a late reply is worth less).  Messages sit in one-slot channels and may be lost at any
 * time; one drone's voter may crash and restart (it then waits RECOVER ticks before voting); one
 * drone may be cut off from the other two for a while (the partition).  Request ids carry a
 * generation bit so a stale reply or release never matches a newer request.  Voters grant to
 * any asker when free: ordering (FCFS) only matters for liveness, and is checked in the
 * simulator, not here.  A requester enters with a majority (2 of 3) of votes with more than one
 * tick left, and must leave before its second-best vote runs out (the clock cannot tick past
 * that while it is inside): the self-fence.
 *
 * Checked: mutual exclusion (assert), a drone cut off for longer than G ticks never enters
 * (assert), no invalid end state (deadlock).  Each drone runs CYCLES cycles; the run ends when
 * every drone is done.
 */

#define N 3
#define L 3
#define G 2
#ifndef RECOVER
#define RECOVER L
#endif
#define CYCLES 1
#ifndef REQUESTERS
#define REQUESTERS 2  /* drones 0 and 1 request; drone 2 only votes (raise to 3 for a longer run) */
#endif
#define IDX(a, b) ((a) * N + (b))
#define linked(a, b) (cut == 255 || ((a) != cut && (b) != cut) || (a) == (b))
/* votes of requester r with more than k ticks left */
#define VOTES(r, k) ((good[IDX(r, 0)] > k) + (good[IDX(r, 1)] > k) + (good[IDX(r, 2)] > k))
#define INFLIGHT(j) (askc[j] > 0 || repc[j] > 0 || relc[j] == 1)
#define COUNTING(j) (askc[j] > 0 || repc[j] > 0 || good[j] > 0)
#define BUSY (COUNTING(0) || COUNTING(1) || COUNTING(2) || COUNTING(3) || COUNTING(4) || \
              COUNTING(5) || COUNTING(6) || COUNTING(7) || COUNTING(8) || \
              vexp[0] > 0 || vexp[1] > 0 || vexp[2] > 0 || rec[0] > 0 || rec[1] > 0 || rec[2] > 0)
/* a drone inside whose second-best vote is about to run out must leave before time moves */
#define FENCED(r) (phase[r] == 2 && VOTES(r, 1) < 2)

byte promise[N];      /* voter v: 0 = free, else 1 + requester */
bit  pgen[N];         /* generation of the request it promised */
byte vexp[N];         /* voter countdown */
byte rec[N];          /* recovery countdown after a restart */
byte askc[N * N];     /* ask r->v in flight: remaining budget, 0 = empty */
bit  askg[N * N];
byte repc[N * N];     /* granted reply v->r in flight: remaining budget */
bit  repg[N * N];
bit  relc[N * N];     /* release r->v in flight */
bit  relg[N * N];
byte good[N * N];     /* requester r's vote from v: remaining budget */
byte phase[N];        /* 0 idle, 1 want, 2 inside, 3 done */
bit  gen[N];
byte cycles[N];
byte inside = 0;
bit  crashed = 0;     /* one crash per run */
byte cut = 255;       /* the drone cut off, 255 = none */
byte cutage = 0;
bit  healed = 0;
byte lost = 0;

#define START(r) \
  :: atomic { phase[r] == 0 && cycles[r] < CYCLES && \
              relc[IDX(r, 0)] == 0 && relc[IDX(r, 1)] == 0 && relc[IDX(r, 2)] == 0 -> \
     gen[r] = 1 - gen[r]; phase[r] = 1; \
     good[IDX(r, 0)] = 0; good[IDX(r, 1)] = 0; good[IDX(r, 2)] = 0 }

#define ASK(r, v) \
  :: atomic { (phase[r] == 1 || phase[r] == 2) && askc[IDX(r, v)] == 0 && linked(r, v) -> \
     askc[IDX(r, v)] = G; askg[IDX(r, v)] = gen[r] }

#define VOTE(r, v) \
  :: atomic { askc[IDX(r, v)] > 0 && linked(r, v) -> \
     if \
     :: rec[v] == 0 && (promise[v] == 0 || (promise[v] == r + 1 && pgen[v] == askg[IDX(r, v)])) -> \
          promise[v] = r + 1; pgen[v] = askg[IDX(r, v)]; vexp[v] = L; \
          repc[IDX(v, r)] = askc[IDX(r, v)]; repg[IDX(v, r)] = askg[IDX(r, v)] \
     :: else -> skip \
     fi; \
     askc[IDX(r, v)] = 0 }

#define COUNT(r, v) \
  :: atomic { repc[IDX(v, r)] > 0 && linked(r, v) -> \
     if \
     :: (phase[r] == 1 || phase[r] == 2) && repg[IDX(v, r)] == gen[r] && \
        repc[IDX(v, r)] > good[IDX(r, v)] -> good[IDX(r, v)] = repc[IDX(v, r)] \
     :: else -> skip \
     fi; \
     repc[IDX(v, r)] = 0 }

#define ENTER(r) \
  :: atomic { phase[r] == 1 && VOTES(r, 1) >= 2 -> \
     assert(inside == 0); \
     assert(!(cut == r && cutage > G)); \
     inside++; phase[r] = 2 }

#define REL(r, v) if :: linked(r, v) -> relc[IDX(r, v)] = 1; relg[IDX(r, v)] = gen[r] :: else -> skip fi
#define EXIT(r) \
  :: atomic { phase[r] == 2 -> \
     inside--; cycles[r]++; \
     if :: cycles[r] < CYCLES -> phase[r] = 0 :: else -> phase[r] = 3 fi; \
     REL(r, 0); REL(r, 1); REL(r, 2) }

#define FREE(r, v) \
  :: atomic { relc[IDX(r, v)] == 1 && linked(r, v) -> \
     if :: promise[v] == r + 1 && pgen[v] == relg[IDX(r, v)] -> promise[v] = 0; vexp[v] = 0 \
        :: else -> skip fi; \
     relc[IDX(r, v)] = 0 }

#ifndef LOSSES
#define LOSSES 2  /* messages the network may lose in one run */
#endif
#define LOSE(j) :: atomic { lost < LOSSES && INFLIGHT(j) -> lost++; askc[j] = 0; repc[j] = 0; relc[j] = 0 }

#define CRASH(v) \
  :: atomic { crashed == 0 -> crashed = 1; \
     promise[v] = 0; vexp[v] = 0; rec[v] = RECOVER; \
     askc[IDX(0, v)] = 0; askc[IDX(1, v)] = 0; askc[IDX(2, v)] = 0; \
     repc[IDX(v, 0)] = 0; repc[IDX(v, 1)] = 0; repc[IDX(v, 2)] = 0; \
     relc[IDX(0, v)] = 0; relc[IDX(1, v)] = 0; relc[IDX(2, v)] = 0 }

#define CUT(r) :: atomic { cut == 255 && healed == 0 -> cut = r; cutage = 0 }

#define DOWN(j) \
  if :: askc[j] > 0 -> askc[j]-- :: else -> skip fi; \
  if :: repc[j] > 0 -> repc[j]-- :: else -> skip fi; \
  if :: good[j] > 0 -> good[j]-- :: else -> skip fi
#define EXPIRE(v) \
  if :: vexp[v] > 0 -> vexp[v]--; if :: vexp[v] == 0 -> promise[v] = 0 :: else -> skip fi \
     :: else -> skip fi; \
  if :: rec[v] > 0 -> rec[v]-- :: else -> skip fi

#define PAIRS(M) M(0, 0) M(0, 1) M(0, 2) M(1, 0) M(1, 1) M(1, 2) M(2, 0) M(2, 1) M(2, 2)

init {
#if REQUESTERS < 3
  phase[2] = 3;
#endif
  do
  START(0) START(1)
#if REQUESTERS > 2
  START(2)
#endif
  PAIRS(ASK)
  PAIRS(VOTE)
  PAIRS(COUNT)
  ENTER(0) ENTER(1) ENTER(2)
  EXIT(0) EXIT(1) EXIT(2)
  PAIRS(FREE)
  LOSE(0) LOSE(1) LOSE(2) LOSE(3) LOSE(4) LOSE(5) LOSE(6) LOSE(7) LOSE(8)
  CRASH(0) CRASH(1) CRASH(2)
  CUT(0) CUT(1) CUT(2)
  :: atomic { cut != 255 -> cut = 255; healed = 1 }
  /* a tick: every countdown moves, unless a drone inside would outlive its self-fence */
  :: atomic { BUSY && !FENCED(0) && !FENCED(1) && !FENCED(2) ->
     DOWN(0); DOWN(1); DOWN(2); DOWN(3); DOWN(4); DOWN(5); DOWN(6); DOWN(7); DOWN(8);
     EXPIRE(0); EXPIRE(1); EXPIRE(2);
     if :: cut != 255 && cutage < G + 1 -> cutage++ :: else -> skip fi }
  /* the run ends when every drone has done its cycles */
  :: atomic { phase[0] == 3 && phase[1] == 3 && phase[2] == 3 -> break }
  od
}
