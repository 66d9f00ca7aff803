// See HandbridgeLiveLinkSource.h. Polls the latest frame once per engine tick (never blocks)
// and pushes each hand's 26 OpenXR joints as parent-relative bone transforms.
#include "HandbridgeLiveLinkSource.h"

#include "ILiveLinkClient.h"
#include "LiveLinkTypes.h"
#include "Roles/LiveLinkAnimationRole.h"
#include "Roles/LiveLinkAnimationTypes.h"

#define LOCTEXT_NAMESPACE "HandbridgeLiveLink"

namespace {

// XR_EXT_hand_tracking joint names and parents (the wrist is the root; the palm hangs on it).
const TCHAR* const JointNames[HB_OPENXR_JOINT_COUNT] = {
    TEXT("Palm"), TEXT("Wrist"),
    TEXT("ThumbMetacarpal"), TEXT("ThumbProximal"), TEXT("ThumbDistal"), TEXT("ThumbTip"),
    TEXT("IndexMetacarpal"), TEXT("IndexProximal"), TEXT("IndexIntermediate"), TEXT("IndexDistal"), TEXT("IndexTip"),
    TEXT("MiddleMetacarpal"), TEXT("MiddleProximal"), TEXT("MiddleIntermediate"), TEXT("MiddleDistal"), TEXT("MiddleTip"),
    TEXT("RingMetacarpal"), TEXT("RingProximal"), TEXT("RingIntermediate"), TEXT("RingDistal"), TEXT("RingTip"),
    TEXT("LittleMetacarpal"), TEXT("LittleProximal"), TEXT("LittleIntermediate"), TEXT("LittleDistal"), TEXT("LittleTip"),
};
const int32 JointParents[HB_OPENXR_JOINT_COUNT] = {
    1, -1,            // palm -> wrist, wrist is the root
    1, 2, 3, 4,       // thumb
    1, 6, 7, 8, 9,    // index
    1, 11, 12, 13, 14,
    1, 16, 17, 18, 19,
    1, 21, 22, 23, 24,
};
const FName LeftSubject(TEXT("Handbridge_Left"));
const FName RightSubject(TEXT("Handbridge_Right"));

FTransform JointWorld(const hb_hand_pose& Hand, int32 Joint) {
  handbridge::UeVector P;
  handbridge::UeQuat Q;
  handbridge::joint_to_unreal(Hand, Joint, P, Q);
  return FTransform(FQuat(Q.x, Q.y, Q.z, Q.w), FVector(P.x, P.y, P.z));
}

}  // namespace

FHandbridgeLiveLinkSource::FHandbridgeLiveLinkSource(const FString& InEndpoint, const FString& InSourceId)
    : Endpoint(InEndpoint), SourceId(InSourceId) {}

FHandbridgeLiveLinkSource::~FHandbridgeLiveLinkSource() { RequestSourceShutdown(); }

void FHandbridgeLiveLinkSource::ReceiveClient(ILiveLinkClient* InClient, FGuid InSourceGuid) {
  Client = InClient;
  SourceGuid = InSourceGuid;
  try {
    Session = MakeUnique<handbridge::Session>(handbridge::Session::open_endpoint(TCHAR_TO_UTF8(*Endpoint)));
    Poses = MakeUnique<handbridge::Subscriber>(Session->subscribe(TCHAR_TO_UTF8(*SourceId)));
  } catch (const std::exception& E) {  // bad endpoint or source id, ABI mismatch
    LastError = UTF8_TO_TCHAR(E.what());
    return;
  }
  PushStaticData(LeftSubject);
  PushStaticData(RightSubject);
  TickHandle = FTSTicker::GetCoreTicker().AddTicker(
      FTickerDelegate::CreateRaw(this, &FHandbridgeLiveLinkSource::Tick), 0.0f);
}

void FHandbridgeLiveLinkSource::PushStaticData(const FName& Subject) {
  FLiveLinkStaticDataStruct Static(FLiveLinkSkeletonStaticData::StaticStruct());
  FLiveLinkSkeletonStaticData& Skeleton = *Static.Cast<FLiveLinkSkeletonStaticData>();
  for (int32 J = 0; J < HB_OPENXR_JOINT_COUNT; ++J) {
    Skeleton.BoneNames.Add(FName(JointNames[J]));
    Skeleton.BoneParents.Add(JointParents[J]);
  }
  Client->PushSubjectStaticData_AnyThread({SourceGuid, Subject}, ULiveLinkAnimationRole::StaticClass(),
                                          MoveTemp(Static));
}

bool FHandbridgeLiveLinkSource::Tick(float /*DeltaTime*/) {
  if (!Poses || !Client) return true;
  try {
    if (Poses->poll_latest(Frame) != handbridge::Poll::NewFrame) return true;
  } catch (const std::exception& E) {
    LastError = UTF8_TO_TCHAR(E.what());
    return true;
  }
  const double Now = FPlatformTime::Seconds();
  for (uint32 H = 0; H < Frame.hand_count; ++H) {
    const hb_hand_pose& Hand = Frame.hands[H];
    if (!Hand.has_joints) continue;  // lost: keep the last pose
    PushHand(Hand.side == HB_SIDE_LEFT ? LeftSubject : RightSubject, Hand, Now);
  }
  return true;
}

void FHandbridgeLiveLinkSource::PushHand(const FName& Subject, const hb_hand_pose& Hand, double WorldTimeSeconds) {
  FTransform World[HB_OPENXR_JOINT_COUNT];
  for (int32 J = 0; J < HB_OPENXR_JOINT_COUNT; ++J) World[J] = JointWorld(Hand, J);
  FLiveLinkFrameDataStruct FrameData(FLiveLinkAnimationFrameData::StaticStruct());
  FLiveLinkAnimationFrameData& Anim = *FrameData.Cast<FLiveLinkAnimationFrameData>();
  Anim.WorldTime = FLiveLinkWorldTime(WorldTimeSeconds);
  Anim.Transforms.Reserve(HB_OPENXR_JOINT_COUNT);
  for (int32 J = 0; J < HB_OPENXR_JOINT_COUNT; ++J) {
    const int32 Parent = JointParents[J];
    Anim.Transforms.Add(Parent < 0 ? World[J] : World[J].GetRelativeTransform(World[Parent]));
  }
  Client->PushSubjectFrameData_AnyThread({SourceGuid, Subject}, MoveTemp(FrameData));
}

bool FHandbridgeLiveLinkSource::IsSourceStillValid() const {
  return Session && Session->state() != HB_STATE_CLOSED;
}

bool FHandbridgeLiveLinkSource::RequestSourceShutdown() {
  if (TickHandle.IsValid()) FTSTicker::GetCoreTicker().RemoveTicker(TickHandle);
  TickHandle.Reset();
  Poses.Reset();
  Session.Reset();
  return true;
}

FText FHandbridgeLiveLinkSource::GetSourceType() const { return LOCTEXT("Type", "handbridge"); }

FText FHandbridgeLiveLinkSource::GetSourceMachineName() const { return FText::FromString(Endpoint); }

FText FHandbridgeLiveLinkSource::GetSourceStatus() const {
  if (!LastError.IsEmpty()) return FText::FromString(LastError);
  if (!Session) return LOCTEXT("Closed", "closed");
  switch (Session->state()) {
    case HB_STATE_CONNECTED: return LOCTEXT("Connected", "connected");
    case HB_STATE_RECONNECTING: return LOCTEXT("Reconnecting", "bridge lost, reconnecting");
    case HB_STATE_INCOMPATIBLE: return LOCTEXT("Incompatible", "bridge speaks a newer wire schema");
    case HB_STATE_DISCONNECTED: return LOCTEXT("Disconnected", "no bridge");
    default: return LOCTEXT("Closed", "closed");
  }
}

#undef LOCTEXT_NAMESPACE
