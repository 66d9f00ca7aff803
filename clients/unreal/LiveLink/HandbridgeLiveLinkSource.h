// A Live Link source for Unreal Engine 5: one animation subject per hand ("Handbridge_Left",
// "Handbridge_Right") whose 26 bones are the OpenXR joints, in Unreal's frame (cm, left-handed,
// Z up). Not built by clients/check (no engine here): copy LiveLink/ into a plugin module whose
// Build.cs depends on "LiveLinkInterface" and "Core", adds clients/native/include and
// clients/unreal/include, links the native library, and sets bEnableExceptions = true
// (handbridge.hpp reports failures as exceptions; they are caught in this file).
#pragma once

#include "CoreMinimal.h"
#include "Containers/Ticker.h"
#include "ILiveLinkSource.h"
#include "Templates/UniquePtr.h"

#include "handbridge/handbridge.hpp"

class ILiveLinkClient;

class FHandbridgeLiveLinkSource : public ILiveLinkSource {
 public:
  FHandbridgeLiveLinkSource(const FString& InEndpoint, const FString& InSourceId);
  virtual ~FHandbridgeLiveLinkSource() override;

  // ILiveLinkSource
  virtual void ReceiveClient(ILiveLinkClient* InClient, FGuid InSourceGuid) override;
  virtual bool IsSourceStillValid() const override;
  virtual bool RequestSourceShutdown() override;
  virtual FText GetSourceType() const override;
  virtual FText GetSourceMachineName() const override;
  virtual FText GetSourceStatus() const override;

 private:
  bool Tick(float DeltaTime);
  void PushStaticData(const FName& Subject);
  void PushHand(const FName& Subject, const hb_hand_pose& Hand, double WorldTimeSeconds);

  FString Endpoint;
  FString SourceId;
  FString LastError;
  ILiveLinkClient* Client = nullptr;
  FGuid SourceGuid;
  FTSTicker::FDelegateHandle TickHandle;
  TUniquePtr<handbridge::Session> Session;
  TUniquePtr<handbridge::Subscriber> Poses;
  hb_pose_frame Frame{};
};
